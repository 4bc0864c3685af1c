//! Training the skill graph (docs/model.md#loss-and-training): seeded batches, per-step encoding of distinct samples,
//! the hand-written step of [`crate::step`] with AdamW, a quality stop rule, and warm starts from
//! an active model.

use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use skillgraph_nn::optim::Adam;

use crate::curve::{CurvePoint, RunStats, WarmStart};
use crate::encoder::init_layers;
use crate::error::GraphError;
use crate::loss::{LossSpec, Losses};
use crate::manifest::Library;
use crate::model::{GraphModel, ModelParts};
use crate::protocol::TrainProtocol;
use crate::samples::{SampleLibrary, SoftSampling};
use crate::schema::Bounds;
use crate::step::{loss_and_grad, Params, Workspace};
use crate::transh::Tables;

/// Reported after every iteration.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainProgress {
    pub iteration: usize,
    pub iterations: usize,
    pub losses: Losses,
    pub distinct_entities: usize,
}

/// Why a warm start from `from` is not possible for `library` and `cfg`, if it is not: the
/// schema (and so the encoder inputs and normalisation) or the encoder shape differ.
pub fn warm_start_blocker(
    library: &Library,
    cfg: &TrainProtocol,
    from: &GraphModel,
) -> Option<String> {
    if from.schema() != &library.schema {
        return Some(
            "the schema changed (features, domains or normalisation ranges): the encoders' \
             inputs differ"
                .into(),
        );
    }
    if from.meta().config.encoder != cfg.encoder {
        return Some("the encoder shape differs from the active model's".into());
    }
    None
}

/// Trains a graph model on `library` from scratch; `progress` is called after every iteration.
pub fn train(
    library: &Library,
    cfg: &TrainProtocol,
    progress: &mut dyn FnMut(&TrainProgress),
) -> Result<GraphModel, GraphError> {
    run(library, cfg, None, progress)
}

/// Trains from `from`: its encoders, and the embedding and relation vectors of every skill whose
/// classes are unchanged; new skills start from the reference initialisation. Fails with
/// [`GraphError::Model`] naming the reason when [`warm_start_blocker`] finds one.
pub fn train_warm(
    library: &Library,
    cfg: &TrainProtocol,
    from: &GraphModel,
    progress: &mut dyn FnMut(&TrainProgress),
) -> Result<GraphModel, GraphError> {
    if let Some(why) = warm_start_blocker(library, cfg, from) {
        return Err(GraphError::Model(format!("no warm start: {why}")));
    }
    let mut model = run(library, cfg, Some(from), progress)?;
    model.descend_from(from.quality());
    Ok(model)
}

fn copy_row(dst: &mut [f32], i: usize, src: &[f32], j: usize, dim: usize) {
    dst[i * dim..(i + 1) * dim].copy_from_slice(&src[j * dim..(j + 1) * dim]);
}

fn run(
    library: &Library,
    cfg: &TrainProtocol,
    warm: Option<&GraphModel>,
    progress: &mut dyn FnMut(&TrainProgress),
) -> Result<GraphModel, GraphError> {
    cfg.validate()?;
    let resolved = library.resolve()?;
    let started = Instant::now();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut samples = SampleLibrary::build(
        &library.schema,
        &resolved,
        cfg.sample_count,
        cfg.edge_sample_fraction,
        &mut rng,
    );
    let n = samples.n_skills;
    let dim = cfg.encoder.dim;
    let mut env_layers = init_layers(samples.env_dim, &cfg.encoder, &mut rng);
    let mut task_layers = init_layers(samples.task_dim, &cfg.encoder, &mut rng);
    let mut tables = Tables::init(n, dim, &mut rng);
    let mut warm_start = None;
    let mut new_skills = Vec::new();
    if let Some(from) = warm {
        env_layers = from.env_encoder.layers().to_vec();
        task_layers = from.task_encoder.layers().to_vec();
        let old = from.tables();
        let mut reused = 0;
        for (i, s) in resolved.skills.iter().enumerate() {
            let Some(j) = from.skills().iter().position(|o| o == s) else {
                new_skills.push(i);
                continue;
            };
            {
                copy_row(&mut tables.skills, i, &old.skills, j, dim);
                copy_row(&mut tables.w_env, i, &old.w_env, j, dim);
                copy_row(&mut tables.d_env, i, &old.d_env, j, dim);
                copy_row(&mut tables.w_task, i, &old.w_task, j, dim);
                copy_row(&mut tables.d_task, i, &old.d_task, j, dim);
                reused += 1;
            }
        }
        warm_start = Some(WarmStart {
            from_version: from.version().to_string(),
            reused_skills: reused,
            new_skills: n - reused,
        });
    }
    let mut params = Params::new(&env_layers, &task_layers, &tables, cfg.encoder.activation);
    let new_skill_params: Vec<std::ops::Range<usize>> = new_skills
        .iter()
        .flat_map(|&i| params.skill_ranges(i))
        .collect();
    let fit_new_only = if new_skills.is_empty() {
        0
    } else {
        cfg.new_skill_iterations
    };
    let mut opt = Adam::new([params.len()], cfg.learning_rate as f32)
        .with_weight_decay(cfg.weight_decay as f32);
    let mut ws = Workspace::default();
    let spec = LossSpec::new(&cfg.loss_weights, cfg.orth_epsilon);
    let env_bounds = Bounds::of(&library.schema.environment);
    let task_bounds = Bounds::of_tasks(&library.schema, &library.schema.task_layout());
    let build = |params: &Params,
                 curve: Vec<CurvePoint>,
                 stats: RunStats|
     -> Result<GraphModel, GraphError> {
        GraphModel::from_parts(ModelParts {
            library,
            config: cfg.clone(),
            env_layers: params.env_layers(),
            task_layers: params.task_layers(),
            tables: params.tables(),
            env_bounds: env_bounds.clone(),
            task_bounds: task_bounds.clone(),
            curve,
            stats,
        })
    };

    let soft = SoftSampling {
        virtual_fraction: cfg.virtual_soft_fraction,
        margin: cfg.soft_margin,
        local_fraction: cfg.local_virtual_fraction,
        neighbour_margin: cfg.neighbour_margin,
        rivals: cfg.loss_weights.rival > 0.0,
        mirrors: cfg.loss_weights.mirror > 0.0,
        twins: cfg.loss_weights.mirror > 0.0 && cfg.loss_weights.twin > 0.0,
    };
    let first_lr = cfg.first_layer_lr_scale as f32;
    let first = params.first_layer_ranges().to_vec();
    let rest = vec![
        first[0].end..first[1].start,
        first[1].end..params.data.len(),
    ];
    let mut curve: Vec<CurvePoint> = Vec::with_capacity(cfg.iterations);
    let mut distinct_total = 0usize;
    let mut steps = 0usize;
    let mut step_seconds = 0.0;
    let mut stopped_early = false;
    let total_steps = cfg.iterations * cfg.steps_per_iteration;
    for iteration in 1..=cfg.iterations {
        if cfg.resample_every_iteration && iteration > 1 {
            samples.resample(&mut rng);
        }
        let mut mean = Losses::default();
        let mut distinct = 0;
        for _ in 0..cfg.steps_per_iteration {
            let t = Instant::now();
            let new_only = iteration <= fit_new_only;
            opt.lr = if new_only {
                cfg.new_skill_learning_rate
            } else {
                cfg.lr_at(steps, total_steps)
            } as f32;
            let batch = samples.step_batch(cfg.batch, soft, &mut rng);
            distinct = batch.distinct_entities();
            distinct_total += distinct;
            let l = loss_and_grad(
                &params,
                &batch,
                samples.env_dim,
                samples.task_dim,
                &LossSpec {
                    encoder_grads: !new_only,
                    ..spec
                },
                &mut ws,
            );
            if !l.total.is_finite() {
                return Err(GraphError::Model(format!(
                    "loss became {} at iteration {iteration}",
                    l.total
                )));
            }
            if new_only {
                opt.step_ranges(&mut params.data, &ws.grads, &new_skill_params);
            } else if first_lr != 1.0 {
                let lr = opt.lr;
                opt.lr = lr * first_lr;
                opt.step_ranges(&mut params.data, &ws.grads, &first);
                opt.lr = lr;
                opt.step_ranges(&mut params.data, &ws.grads, &rest);
            } else {
                opt.step(&mut params.data, &ws.grads);
            }
            mean.add(&l, 1.0 / cfg.steps_per_iteration as f64);
            steps += 1;
            step_seconds += t.elapsed().as_secs_f64();
        }
        curve.push(CurvePoint {
            iteration,
            losses: mean,
        });
        progress(&TrainProgress {
            iteration,
            iterations: cfg.iterations,
            losses: mean,
            distinct_entities: distinct,
        });
        if let Some(es) = &cfg.early_stop {
            let w = es.check_every;
            if iteration % w == 0 && iteration >= es.min_iterations && iteration < cfg.iterations {
                let probe = build(&params, Vec::new(), RunStats::placeholder())?;
                if probe.quality().holds_against(warm.map(GraphModel::quality)) {
                    stopped_early = true;
                    break;
                }
            }
        }
    }
    let seconds = started.elapsed().as_secs_f64();
    let stats = RunStats {
        iterations_run: curve.len(),
        steps,
        seconds,
        mean_step_ms: 1e3 * step_seconds / steps.max(1) as f64,
        mean_distinct_entities: distinct_total as f64 / steps.max(1) as f64,
        stopped_early,
        final_losses: curve.last().map(|c| c.losses).unwrap_or_default(),
        warm_start,
    };
    build(&params, curve, stats)
}

#[cfg(test)]
mod warm_tests {
    use super::*;
    use crate::encoder::{Activation, EncoderConfig};
    use crate::manifest::tests::shipped;

    fn tiny(iterations: usize) -> TrainProtocol {
        TrainProtocol {
            iterations,
            batch: 32,
            encoder: EncoderConfig {
                hidden: vec![24],
                dim: 16,
                activation: Activation::Tanh,
            },
            early_stop: None,
            ..TrainProtocol::default()
        }
    }

    #[test]
    fn the_new_skill_phase_of_a_warm_run_changes_only_the_new_skills() {
        let full = shipped();
        let mut smaller = full.clone();
        let new = smaller.skills.pop().unwrap().name;
        let from = train(&smaller, &tiny(3), &mut |_| {}).unwrap();
        let dim = 16;
        let rows = |t: &Tables, i: usize| {
            [&t.skills, &t.w_env, &t.d_env, &t.w_task, &t.d_task]
                .map(|v| v[i * dim..(i + 1) * dim].to_vec())
        };

        let mut cfg = tiny(3).warm();
        cfg.new_skill_iterations = 2;
        cfg.iterations = 2;
        let warm = train_warm(&full, &cfg, &from, &mut |_| {}).unwrap();
        assert!(warm.env_encoder.layers() == from.env_encoder.layers());
        assert!(warm.task_encoder.layers() == from.task_encoder.layers());
        for (i, s) in warm.skills().iter().enumerate() {
            match from.skills().iter().position(|o| o == s) {
                Some(j) => assert_eq!(rows(warm.tables(), i), rows(from.tables(), j), "{}", s.name),
                None => assert_eq!(s.name, new),
            }
        }

        // One joint iteration after the new-skill phase moves the encoders too.
        cfg.iterations += 1;
        let joint = train_warm(&full, &cfg, &from, &mut |_| {}).unwrap();
        assert!(joint.env_encoder.layers() != from.env_encoder.layers());
    }
}
