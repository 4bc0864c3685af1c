//! The hand-written step's gradients against candle's autograd: the loss of one step written
//! with candle tensors, differentiated by autograd, is the oracle of [`skillgraph_graph::step`].

use candle_core::{Device, Tensor, Var};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use skillgraph_graph::encoder::{init_layers, Activation, EncoderConfig, TrainableEncoder};
use skillgraph_graph::loss::{LossSpec, Losses, RIVAL_MARGIN, SELECT_TARGET};
use skillgraph_graph::samples::{SampleLibrary, SoftMargin, SoftSampling, StepBatch};
use skillgraph_graph::step::{loss_and_grad, Params, Workspace};
use skillgraph_graph::transh::{score_rows, Tables};
use skillgraph_graph::{Library, TrainProtocol};

fn shipped() -> Library {
    Library::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../skills")).unwrap()
}

/// All trainable parameters of a graph, as candle variables.
struct Oracle {
    env: TrainableEncoder,
    task: TrainableEncoder,
    skills: Var,
    w_env: Var,
    d_env: Var,
    w_task: Var,
    d_task: Var,
}

fn row_norms(x: &Tensor) -> candle_core::Result<Tensor> {
    (x.sqr()?.sum(1)? + 1e-12)?.sqrt()
}

/// The reference loss of one step; returns the differentiable total and its terms.
fn step_loss(
    p: &Oracle,
    samples: &SampleLibrary,
    b: &StepBatch,
    cfg: &TrainProtocol,
    dev: &Device,
) -> candle_core::Result<(Tensor, Losses)> {
    // Each distinct sample of the step is encoded once; rows below gather from these blocks.
    let block =
        |inputs: &[f32], dim: usize| Tensor::from_slice(inputs, (inputs.len() / dim, dim), dev);
    let env_enc = p.env.forward(&block(&b.env_inputs, samples.env_dim)?)?;
    let task_enc = p.task.forward(&block(&b.task_inputs, samples.task_dim)?)?;
    let entities = Tensor::cat(&[&env_enc, &task_enc, p.skills.as_tensor()], 0)?;
    let w_all = Tensor::cat(&[p.w_env.as_tensor(), p.w_task.as_tensor()], 0)?;
    let d_all = Tensor::cat(&[p.d_env.as_tensor(), p.d_task.as_tensor()], 0)?;
    let idx = |v: &[u32]| Tensor::from_slice(v, v.len(), dev);
    let s = score_rows(
        &entities.index_select(&idx(&b.head)?, 0)?,
        &w_all.index_select(&idx(&b.rel_w)?, 0)?,
        &d_all.index_select(&idx(&b.rel_d)?, 0)?,
        &entities.index_select(&idx(&b.tail)?, 0)?,
    )?;
    let n = b.batch;
    let pos = s.narrow(0, 0, 2 * n)?;
    let soft = s.narrow(0, 2 * n, 2 * n)?;
    let neg = s.narrow(0, 4 * n, 4 * n)?;
    let score = ((&pos - 1.0)?.sqr()?.mean_all()? + neg.sqr()?.mean_all()?)?;
    let delta = Tensor::from_slice(&b.soft_margin, 2 * n, dev)?;
    let virt = Tensor::from_slice(&b.soft_virtual, 2 * n, dev)?;
    let n_virt: f32 = b.soft_virtual.iter().sum();
    let gap = (&soft - (1.0 - delta)?)?;
    // The hinge of the reference on real soft samples; virtual ones are fitted to 1 − δ instead.
    let n_real = (2.0 * n as f64 - n_virt as f64).max(1.0);
    let ranking = ((gap.relu()? * (1.0 - &virt)?)?.sum_all()? / n_real)?;
    let calibration = ((gap.sqr()? * &virt)?.sum_all()? / (n_virt as f64).max(1.0))?;
    // The select hinge over the positives and the virtual points inside their class.
    let in_class: Vec<f32> = b
        .soft_virtual
        .iter()
        .zip(&b.soft_margin)
        .map(|(&v, &m)| if v != 0.0 && m == 0.0 { 1.0 } else { 0.0 })
        .collect();
    let n_in = 2.0 * n as f64 + in_class.iter().sum::<f32>() as f64;
    let in_class = Tensor::from_slice(&in_class, 2 * n, dev)?;
    let short = |x: &Tensor| (SELECT_TARGET - x)?.relu()?.sqr();
    let select = ((short(&pos)?.sum_all()? + (short(&soft)? * &in_class)?.sum_all()?)? / n_in)?;
    // The rival hinge: each rival row against the positive row it names.
    let rival = if b.rival_anchor.is_empty() {
        Tensor::zeros((), candle_core::DType::F32, dev)?
    } else {
        let m = b.rival_anchor.len();
        let rivals = s.narrow(0, 8 * n, m)?;
        let anchors = s.index_select(&idx(&b.rival_anchor)?, 0)?;
        ((rivals - anchors)? + RIVAL_MARGIN)?
            .relu()?
            .sqr()?
            .mean_all()?
    };
    // The mirror loss: per pair, rows (below, lower), (below, upper), (above, lower),
    // (above, upper); the sum of the two differences squared.
    let mirror = if b.mirror.is_empty() {
        Tensor::zeros((), candle_core::DType::F32, dev)?
    } else {
        let row = |k: u32| -> Vec<u32> { b.mirror.iter().map(|&r| r + k).collect() };
        let at = |k: u32| s.index_select(&idx(&row(k))?, 0);
        ((at(0)? - at(1)?)? + (at(2)? - at(3)?)?)?
            .sqr()?
            .mean_all()?
    };
    // The twin loss: per pair, an env point of the shared class by the lower, then the upper
    // skill; the difference squared.
    let twin = if b.twin.is_empty() {
        Tensor::zeros((), candle_core::DType::F32, dev)?
    } else {
        let row = |k: u32| -> Vec<u32> { b.twin.iter().map(|&r| r + k).collect() };
        let at = |k: u32| s.index_select(&idx(&row(k))?, 0);
        (at(0)? - at(1)?)?.sqr()?.mean_all()?
    };
    let ent = |x: &Tensor| (row_norms(x)? - 1.0)?.relu()?.mean_all();
    let entity = ((ent(&env_enc)? + ent(&task_enc)?)? + ent(p.skills.as_tensor())?)?;
    let w_hat = w_all.broadcast_div(&row_norms(&w_all)?.unsqueeze(1)?)?;
    let d_hat = d_all.broadcast_div(&row_norms(&d_all)?.unsqueeze(1)?)?;
    let eps2 = cfg.orth_epsilon * cfg.orth_epsilon;
    let orth = ((w_hat * d_hat)?.sum(1)?.sqr()? - eps2)?
        .relu()?
        .mean_all()?;
    let k = &cfg.loss_weights;
    let total = (((((((&ranking * k.ranking)? + ((&score + &calibration)? * k.score)?)?
        + (&select * k.select)?)?
        + (&rival * k.rival)?)?
        + (&mirror * k.mirror)?)?
        + (&twin * k.twin)?)?
        + ((&entity + &orth)? * k.regular)?)?;
    let scalar = |t: &Tensor| t.to_scalar::<f32>().map(f64::from);
    let losses = Losses {
        total: scalar(&total)?,
        ranking: scalar(&ranking)?,
        score: scalar(&score)?,
        calibration: scalar(&calibration)?,
        select: scalar(&select)?,
        entity: scalar(&entity)?,
        orth: scalar(&orth)?,
        rival: scalar(&rival)?,
        mirror: scalar(&mirror)?,
        twin: scalar(&twin)?,
    };
    Ok((total, losses))
}

/// `soft.rivals` also turns the rival hinge on (weight 5, half the samples at a face).
fn check(activation: Activation, soft: SoftSampling) {
    let lib = shipped();
    let resolved = lib.resolve().unwrap();
    let mut cfg = TrainProtocol {
        encoder: EncoderConfig {
            hidden: vec![24, 24],
            dim: 16,
            activation,
        },
        ..TrainProtocol::default()
    };
    let edge = if soft.rivals {
        cfg.loss_weights.rival = 5.0;
        0.5
    } else {
        0.0
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let samples = SampleLibrary::build(&lib.schema, &resolved, 6, edge, &mut rng);
    let env = init_layers(samples.env_dim, &cfg.encoder, &mut rng);
    let task = init_layers(samples.task_dim, &cfg.encoder, &mut rng);
    let tables = Tables::init(samples.n_skills, 16, &mut rng);
    let batch = samples.step_batch(24, soft, &mut rng);
    assert_eq!(soft.mirrors, !batch.mirror.is_empty());
    assert_eq!(soft.twins, !batch.twin.is_empty());

    let hand = Params::new(&env, &task, &tables, activation);
    let mut ws = Workspace::default();
    let spec = LossSpec::new(&cfg.loss_weights, cfg.orth_epsilon);
    let got = loss_and_grad(
        &hand,
        &batch,
        samples.env_dim,
        samples.task_dim,
        &spec,
        &mut ws,
    );

    let dev = Device::Cpu;
    let n = samples.n_skills;
    let var = |v: &[f32]| Var::from_tensor(&Tensor::from_slice(v, (n, 16), &dev).unwrap()).unwrap();
    let oracle = Oracle {
        env: TrainableEncoder::new(&env, activation, &dev).unwrap(),
        task: TrainableEncoder::new(&task, activation, &dev).unwrap(),
        skills: var(&tables.skills),
        w_env: var(&tables.w_env),
        d_env: var(&tables.d_env),
        w_task: var(&tables.w_task),
        d_task: var(&tables.d_task),
    };
    let (total, want) = step_loss(&oracle, &samples, &batch, &cfg, &dev).unwrap();
    for (name, a, b) in [
        ("total", got.total, want.total),
        ("ranking", got.ranking, want.ranking),
        ("score", got.score, want.score),
        ("calibration", got.calibration, want.calibration),
        ("select", got.select, want.select),
        ("entity", got.entity, want.entity),
        ("orth", got.orth, want.orth),
        ("rival", got.rival, want.rival),
        ("mirror", got.mirror, want.mirror),
        ("twin", got.twin, want.twin),
    ] {
        assert!(
            (a - b).abs() <= 1e-5 * (1.0 + b.abs()),
            "{name}: {a} vs {b}"
        );
    }
    assert!(
        want.entity > 0.0 && want.orth > 0.0 && want.select > 0.0,
        "every term is active: {want:?}"
    );
    assert_eq!(soft.rivals, want.rival > 0.0, "{want:?}");
    let grads = total.backward().unwrap();
    let mut flat = Vec::new();
    for (w, b) in oracle.env.layers.iter().chain(&oracle.task.layers) {
        for v in [w, b] {
            let g = grads.get(v.as_tensor()).unwrap();
            flat.extend(g.flatten_all().unwrap().to_vec1::<f32>().unwrap());
        }
    }
    for v in [
        &oracle.skills,
        &oracle.w_env,
        &oracle.w_task,
        &oracle.d_env,
        &oracle.d_task,
    ] {
        let g = grads.get(v.as_tensor()).unwrap();
        flat.extend(g.flatten_all().unwrap().to_vec1::<f32>().unwrap());
    }
    assert_eq!(flat.len(), ws.grads.len());
    let scale = flat.iter().fold(0.0f32, |m, x| m.max(x.abs()));
    let worst = flat
        .iter()
        .zip(&ws.grads)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(
        worst <= 2e-5 * scale.max(1e-3),
        "worst gradient error {worst} (scale {scale})"
    );
}

#[test]
fn hand_written_gradients_equal_candle_autograd() {
    let calibrated = SoftSampling {
        virtual_fraction: 0.5,
        margin: SoftMargin::Class,
        local_fraction: 0.5,
        neighbour_margin: 0.0,
        rivals: false,
        mirrors: false,
        twins: false,
    };
    let reference = SoftSampling {
        virtual_fraction: 0.0,
        margin: SoftMargin::Sample,
        local_fraction: 0.0,
        neighbour_margin: 0.0,
        rivals: false,
        mirrors: false,
        twins: false,
    };
    check(Activation::Tanh, calibrated);
    check(Activation::LeakyRelu, reference);
    check(Activation::Relu, calibrated);
    check(
        Activation::Tanh,
        SoftSampling {
            rivals: true,
            ..calibrated
        },
    );
    // the mirror loss (weight 10 in the default), on the mirror pairs' rows
    check(
        Activation::Tanh,
        SoftSampling {
            rivals: true,
            mirrors: true,
            ..calibrated
        },
    );
    // with the twin loss (weight 10 in the default) on the twin pairs' rows
    check(
        Activation::Tanh,
        SoftSampling {
            rivals: true,
            mirrors: true,
            twins: true,
            ..calibrated
        },
    );
}
