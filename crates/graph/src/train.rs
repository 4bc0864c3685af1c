//! Training the skill graph (SPEC §3.4): the reference loss (ranking + score + entity-norm +
//! orthogonality), AdamW, seeded batches, per-step encoding of distinct samples, early stop.

use std::time::Instant;

use candle_core::{Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::encoder::{init_layers, EncoderConfig, TrainableEncoder};
use crate::library::Library;
use crate::model::{GraphModel, ModelParts, ALPHA_HIGH};
use crate::samples::{SampleLibrary, SoftMargin, SoftSampling, StepBatch, DEFAULT_SAMPLE_COUNT};
use crate::transh::{score_rows, Tables};
use crate::GraphError;

/// Loss weights of the reference: 1.5·ranking + 1.5·score + 0.5·(entity terms + orth) (SPEC §3.4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LossWeights {
    pub ranking: f64,
    pub score: f64,
    pub regular: f64,
}

impl Default for LossWeights {
    fn default() -> Self {
        LossWeights {
            ranking: 1.5,
            score: 1.5,
            regular: 0.5,
        }
    }
}

/// Early stop: every `check_every` iterations, stop once the mean loss of the last window improved
/// by less than `min_rel_improvement` over the window before it and every skill's class centre
/// ranks it first with S ≥ α_high + [`EARLY_STOP_MARGIN`] (quality holds, with room to spare).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EarlyStop {
    pub check_every: usize,
    pub min_rel_improvement: f64,
}

/// Score margin above α_high that every class centre needs before training may stop early.
pub const EARLY_STOP_MARGIN: f64 = 0.005;

/// Everything that defines a training run; stored with the model it produced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainConfig {
    /// Seed of every random draw (ref: 226).
    pub seed: u64,
    /// Samples per class (ref: 50).
    pub sample_count: usize,
    pub encoder: EncoderConfig,
    /// Outer iterations M (paper and ref: 500).
    pub iterations: usize,
    /// Optimisation steps per iteration (ref: 10).
    pub steps_per_iteration: usize,
    /// Rows per sample kind and step (paper: 256; ref: 1028).
    pub batch: usize,
    /// AdamW learning rate and weight decay (ref: 3e-4, PyTorch default 0.01).
    pub learning_rate: f64,
    pub weight_decay: f64,
    pub loss_weights: LossWeights,
    /// ε of the orthogonality term ReLU((ŵ·d/‖d‖)² − ε²) (ref: 1e-4).
    pub orth_epsilon: f64,
    /// Fraction of soft samples drawn as virtual points between and around the classes instead of
    /// other classes' samples (project choice, docs/decisions.md; 0 = the reference).
    pub virtual_soft_fraction: f64,
    /// Margin of real soft samples: per sample pair (reference) or to the skill's class.
    pub soft_margin: SoftMargin,
    pub early_stop: Option<EarlyStop>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            seed: 226,
            sample_count: DEFAULT_SAMPLE_COUNT,
            encoder: EncoderConfig::default(),
            iterations: 500,
            steps_per_iteration: 10,
            batch: 256,
            learning_rate: 3e-4,
            weight_decay: 0.01,
            loss_weights: LossWeights::default(),
            orth_epsilon: 1e-4,
            virtual_soft_fraction: 1.0,
            soft_margin: SoftMargin::Class,
            early_stop: Some(EarlyStop {
                check_every: 20,
                min_rel_improvement: 0.1,
            }),
        }
    }
}

impl TrainConfig {
    pub fn validate(&self) -> Result<(), GraphError> {
        let positive = [
            ("sample_count", self.sample_count),
            ("iterations", self.iterations),
            ("steps_per_iteration", self.steps_per_iteration),
            ("batch", self.batch),
            ("encoder.dim", self.encoder.dim),
        ];
        for (field, v) in positive {
            if v == 0 {
                return Err(GraphError::input(field, "must be positive"));
            }
        }
        if self.encoder.hidden.contains(&0) {
            return Err(GraphError::input(
                "encoder.hidden",
                "widths must be positive",
            ));
        }
        if !(0.0..=1.0).contains(&self.virtual_soft_fraction) {
            return Err(GraphError::input(
                "virtual_soft_fraction",
                "must be within [0, 1]",
            ));
        }
        for (field, v) in [
            ("learning_rate", self.learning_rate),
            ("weight_decay", self.weight_decay),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(GraphError::input(field, "must be a finite number ≥ 0"));
            }
        }
        Ok(())
    }
}

/// The loss terms of one step (or their mean over an iteration).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Losses {
    pub total: f64,
    pub ranking: f64,
    pub score: f64,
    /// Fit of virtual soft samples to S = 1 − δ (0 without virtual samples).
    pub calibration: f64,
    pub entity: f64,
    pub orth: f64,
}

impl Losses {
    fn add(&mut self, o: &Losses, k: f64) {
        self.total += k * o.total;
        self.ranking += k * o.ranking;
        self.score += k * o.score;
        self.calibration += k * o.calibration;
        self.entity += k * o.entity;
        self.orth += k * o.orth;
    }
}

/// Reported after every iteration.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainProgress {
    pub iteration: usize,
    pub iterations: usize,
    pub losses: Losses,
    pub distinct_entities: usize,
}

/// Loss curve point: the mean losses of one iteration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    pub iteration: usize,
    pub losses: Losses,
}

/// Summary numbers of a finished run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunStats {
    pub iterations_run: usize,
    pub steps: usize,
    pub seconds: f64,
    pub mean_step_ms: f64,
    pub mean_distinct_entities: f64,
    pub stopped_early: bool,
    pub final_losses: Losses,
}

/// All trainable parameters of a graph.
struct Params {
    env: TrainableEncoder,
    task: TrainableEncoder,
    skills: Var,
    w_env: Var,
    d_env: Var,
    w_task: Var,
    d_task: Var,
}

impl Params {
    fn vars(&self) -> Vec<Var> {
        let mut v = self.env.vars();
        v.extend(self.task.vars());
        v.extend(
            [
                &self.skills,
                &self.w_env,
                &self.d_env,
                &self.w_task,
                &self.d_task,
            ]
            .map(|x| x.clone()),
        );
        v
    }

    fn tables(&self) -> candle_core::Result<Tables> {
        let flat = |v: &Var| v.as_tensor().flatten_all()?.to_vec1::<f32>();
        Ok(Tables {
            skills: flat(&self.skills)?,
            w_env: flat(&self.w_env)?,
            d_env: flat(&self.d_env)?,
            w_task: flat(&self.w_task)?,
            d_task: flat(&self.d_task)?,
        })
    }
}

fn row_norms(x: &Tensor) -> candle_core::Result<Tensor> {
    (x.sqr()?.sum(1)? + 1e-12)?.sqrt()
}

/// The reference loss of one step; returns the differentiable total and its terms.
fn step_loss(
    p: &Params,
    samples: &SampleLibrary,
    b: &StepBatch,
    cfg: &TrainConfig,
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
    let score = ((pos - 1.0)?.sqr()?.mean_all()? + neg.sqr()?.mean_all()?)?;
    let delta = Tensor::from_slice(&b.soft_margin, 2 * n, dev)?;
    let virt = Tensor::from_slice(&b.soft_virtual, 2 * n, dev)?;
    let n_virt: f32 = b.soft_virtual.iter().sum();
    let gap = (soft - (1.0 - delta)?)?;
    // The hinge of the reference on real soft samples; virtual ones are fitted to 1 − δ instead.
    let n_real = (2.0 * n as f64 - n_virt as f64).max(1.0);
    let ranking = ((gap.relu()? * (1.0 - &virt)?)?.sum_all()? / n_real)?;
    let calibration = ((gap.sqr()? * &virt)?.sum_all()? / (n_virt as f64).max(1.0))?;
    let ent = |x: &Tensor| (row_norms(x)? - 1.0)?.relu()?.mean_all();
    let entity = ((ent(&env_enc)? + ent(&task_enc)?)? + ent(p.skills.as_tensor())?)?;
    let w_hat = w_all.broadcast_div(&row_norms(&w_all)?.unsqueeze(1)?)?;
    let d_hat = d_all.broadcast_div(&row_norms(&d_all)?.unsqueeze(1)?)?;
    let eps2 = cfg.orth_epsilon * cfg.orth_epsilon;
    let orth = ((w_hat * d_hat)?.sum(1)?.sqr()? - eps2)?
        .relu()?
        .mean_all()?;
    let k = &cfg.loss_weights;
    let total = (((&ranking * k.ranking)? + ((&score + &calibration)? * k.score)?)?
        + ((&entity + &orth)? * k.regular)?)?;
    let scalar = |t: &Tensor| t.to_scalar::<f32>().map(f64::from);
    let losses = Losses {
        total: scalar(&total)?,
        ranking: scalar(&ranking)?,
        score: scalar(&score)?,
        calibration: scalar(&calibration)?,
        entity: scalar(&entity)?,
        orth: scalar(&orth)?,
    };
    Ok((total, losses))
}

/// Trains a graph model on `library`; `progress` is called after every iteration.
pub fn train(
    library: &Library,
    cfg: &TrainConfig,
    progress: &mut dyn FnMut(&TrainProgress),
) -> Result<GraphModel, GraphError> {
    cfg.validate()?;
    let resolved = library.resolve()?;
    let started = Instant::now();
    let dev = Device::Cpu;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let samples = SampleLibrary::build(&library.schema, &resolved, cfg.sample_count, &mut rng);
    let n = samples.n_skills;
    let dim = cfg.encoder.dim;
    let env_layers = init_layers(samples.env_dim, &cfg.encoder, &mut rng);
    let task_layers = init_layers(samples.task_dim, &cfg.encoder, &mut rng);
    let tables = Tables::init(n, dim, &mut rng);
    let var = |v: &[f32]| -> candle_core::Result<Var> {
        Var::from_tensor(&Tensor::from_slice(v, (n, dim), &dev)?)
    };
    let params = Params {
        env: TrainableEncoder::new(&env_layers, cfg.encoder.activation, &dev)?,
        task: TrainableEncoder::new(&task_layers, cfg.encoder.activation, &dev)?,
        skills: var(&tables.skills)?,
        w_env: var(&tables.w_env)?,
        d_env: var(&tables.d_env)?,
        w_task: var(&tables.w_task)?,
        d_task: var(&tables.d_task)?,
    };
    let mut opt = AdamW::new(
        params.vars(),
        ParamsAdamW {
            lr: cfg.learning_rate,
            weight_decay: cfg.weight_decay,
            ..ParamsAdamW::default()
        },
    )?;

    let build = |params: &Params,
                 curve: Vec<CurvePoint>,
                 stats: RunStats|
     -> Result<GraphModel, GraphError> {
        GraphModel::from_parts(ModelParts {
            library,
            config: cfg.clone(),
            env_layers: params.env.export()?,
            task_layers: params.task.export()?,
            tables: params.tables()?,
            env_bounds: samples.env_bounds.clone(),
            task_bounds: samples.task_bounds.clone(),
            curve,
            stats,
        })
    };

    let soft = SoftSampling {
        virtual_fraction: cfg.virtual_soft_fraction,
        margin: cfg.soft_margin,
    };
    let mut curve: Vec<CurvePoint> = Vec::with_capacity(cfg.iterations);
    let mut distinct_total = 0usize;
    let mut steps = 0usize;
    let mut stopped_early = false;
    for iteration in 1..=cfg.iterations {
        let mut mean = Losses::default();
        let mut distinct = 0;
        for _ in 0..cfg.steps_per_iteration {
            let batch = samples.step_batch(cfg.batch, soft, &mut rng);
            distinct = batch.distinct_entities();
            distinct_total += distinct;
            let (loss, terms) = step_loss(&params, &samples, &batch, cfg, &dev)?;
            if !terms.total.is_finite() {
                return Err(GraphError::Model(format!(
                    "loss became {} at iteration {iteration}",
                    terms.total
                )));
            }
            opt.backward_step(&loss)?;
            mean.add(&terms, 1.0 / cfg.steps_per_iteration as f64);
            steps += 1;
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
            if iteration % w == 0 && iteration >= 2 * w && iteration < cfg.iterations {
                let window = |from: usize| {
                    curve[from..from + w]
                        .iter()
                        .map(|c| c.losses.total)
                        .sum::<f64>()
                        / w as f64
                };
                let (prev, last) = (window(curve.len() - 2 * w), window(curve.len() - w));
                if (prev - last) / prev.abs().max(1e-12) < es.min_rel_improvement {
                    let probe = build(&params, Vec::new(), RunStats::placeholder())?;
                    let q = probe.quality();
                    if q.all_centres_first && q.min_centre_score >= ALPHA_HIGH + EARLY_STOP_MARGIN {
                        stopped_early = true;
                        break;
                    }
                }
            }
        }
    }
    let seconds = started.elapsed().as_secs_f64();
    let stats = RunStats {
        iterations_run: curve.len(),
        steps,
        seconds,
        mean_step_ms: 1e3 * seconds / steps.max(1) as f64,
        mean_distinct_entities: distinct_total as f64 / steps.max(1) as f64,
        stopped_early,
        final_losses: curve.last().map(|c| c.losses).unwrap_or_default(),
    };
    build(&params, curve, stats)
}

impl RunStats {
    fn placeholder() -> RunStats {
        RunStats {
            iterations_run: 0,
            steps: 0,
            seconds: 0.0,
            mean_step_ms: 0.0,
            mean_distinct_entities: 0.0,
            stopped_early: false,
            final_losses: Losses::default(),
        }
    }
}

/// Writes the loss curve as CSV (`iteration,total,ranking,score,calibration,entity,orth`).
pub fn curve_csv(curve: &[CurvePoint]) -> String {
    let mut s = String::from("iteration,total,ranking,score,calibration,entity,orth\n");
    for c in curve {
        let l = &c.losses;
        s.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            c.iteration, l.total, l.ranking, l.score, l.calibration, l.entity, l.orth
        ));
    }
    s
}

/// Plots the loss curve (log scale) into a PNG.
pub fn plot_curve(curve: &[CurvePoint], path: &std::path::Path) -> Result<(), GraphError> {
    use skillgraph_plot::{line_chart, Series};
    let pick = |f: fn(&Losses) -> f64| -> Vec<(f64, f64)> {
        curve
            .iter()
            .map(|c| (c.iteration as f64, f(&c.losses)))
            .collect()
    };
    let (total, ranking, score) = (pick(|l| l.total), pick(|l| l.ranking), pick(|l| l.score));
    let (calibration, entity) = (pick(|l| l.calibration), pick(|l| l.entity));
    let named = [
        ("total", &total),
        ("ranking", &ranking),
        ("score", &score),
        ("calibration", &calibration),
        ("entity", &entity),
    ];
    let series: Vec<Series> = named
        .iter()
        .map(|(name, points)| Series { name, points })
        .collect();
    line_chart(
        path,
        "skill-graph training loss",
        "iteration",
        "loss",
        &series,
        true,
    )
    .map_err(|e| GraphError::Model(e.to_string()))
}
