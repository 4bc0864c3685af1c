//! Training the high level (docs/hrl.md): one MAPPO policy per team, whole-scenario episodes of the
//! base case decided every `train_interval` steps, each team's rows kept in an experience buffer
//! across episodes, one update of fresh batches per episode once the buffer holds `gate` rows.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};
use skillgraph_sim::scenario::ScenarioConfig;

use super::log::{UpdateLog, UpdateRow};
use super::{
    obs_dim, run_protocol, Available, MappoDecider, TeamRecord, DECISION_INTERVAL,
    TRAIN_SCENARIO_SEEDS,
};
use crate::mappo::buffer::Buffer;
use crate::mappo::learner::{Head, Mappo};
use crate::mappo::math::gae;
use crate::mappo::MappoConfig;
use crate::policy::Policy;
use crate::seed::stream;
use crate::MarlError;

/// Rows each team's buffer holds (the reference's `data_buffer_length`, docs/hrl.md).
pub const BUFFER_ROWS: usize = 10_000;
/// A team's first update comes once its buffer holds this many rows (half the buffer, as the
/// reference's gate).
pub const GATE_ROWS: usize = 5_000;
/// Steps between two decisions while training: every step, one row per simulator step as the
/// reference's 300-step high-level episodes imply (docs/experiments/hrl-reference-config.md).
pub const TRAIN_INTERVAL: u32 = 1;

/// How the high level is trained and evaluated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HighLevelSpec {
    /// `batch_size` rows per drawn batch, `ppo_epochs` draws per update.
    pub config: MappoConfig,
    /// Steps between decisions in evaluation (the protocol both schemes share).
    pub interval: u32,
    /// Steps between decisions while training.
    pub train_interval: u32,
    pub buffer: usize,
    pub gate: usize,
    pub velocity: bool,
}

impl Default for HighLevelSpec {
    fn default() -> Self {
        Self {
            config: MappoConfig::high_level(),
            interval: DECISION_INTERVAL,
            train_interval: TRAIN_INTERVAL,
            buffer: BUFFER_ROWS,
            gate: GATE_ROWS,
            velocity: false,
        }
    }
}

/// The trained policies of teams A and B, the per-update log, the mean decisions per episode of
/// each team and the training time.
pub struct HighLevel {
    pub learners: [Mappo; 2],
    pub log: UpdateLog,
    pub decisions_per_episode: [f64; 2],
    pub train_s: f64,
}

/// Decision success per stage of `record`'s rows (`None` for a stage without rows), summed into
/// `hits` and `counts`.
fn count_stages(record: &TeamRecord, hits: &mut [usize; 3], counts: &mut [usize; 3]) {
    for (stage, r) in record.stages.iter().zip(&record.rewards) {
        let k = stage.number() - 1;
        counts[k] += 1;
        hits[k] += usize::from(*r == 0.0);
    }
}

/// Trains both teams' high levels for `available` on `scenario` (the base case), scenario seeds
/// [`TRAIN_SCENARIO_SEEDS`] + 1000·seed + episode; `on_update` sees every logged update.
pub fn train_high_level(
    spec: &HighLevelSpec,
    scenario: &ScenarioConfig,
    available: &Available,
    policies: &HashMap<String, Policy>,
    seed: u64,
    mut on_update: impl FnMut(&UpdateRow),
) -> Result<HighLevel, MarlError> {
    let started = std::time::Instant::now();
    if spec.gate == 0 || spec.gate > spec.buffer {
        return Err(MarlError::Config(
            "the update gate must be between 1 and the buffer's rows".into(),
        ));
    }
    let mut config = spec.config;
    config.seed = seed;
    let od = obs_dim(spec.velocity);
    let head = Head::Discrete {
        actions: available.names.len(),
    };
    let mut learners = [
        Mappo::new(config, head, od, 2 * od, &mut stream(seed, 20))?,
        Mappo::new(config, head, od, 2 * od, &mut stream(seed, 22))?,
    ];
    let mut update_rngs = [stream(seed, 21), stream(seed, 23)];
    let mut buffers = [Buffer::new(spec.buffer), Buffer::new(spec.buffer)];
    let mut pending = [([0usize; 3], [0usize; 3]); 2];
    let mut log = UpdateLog::default();
    let mut decisions = [0usize; 2];
    for episode in 0..config.episodes {
        let scenario_seed = TRAIN_SCENARIO_SEEDS + 1000 * seed + episode as u64;
        let [a, b] = &learners;
        let mut decider = MappoDecider::new([a, b], available, 0.0, scenario_seed ^ 0x5eed, true);
        run_protocol(
            scenario,
            scenario_seed,
            spec.train_interval,
            spec.velocity,
            &mut decider,
            policies,
        )?;
        for (team, mut record) in decider.records.into_iter().enumerate() {
            if record.batch.rows == 0 {
                continue;
            }
            decisions[team] += record.batch.rows;
            let (adv, ret) = gae(
                &record.rewards,
                &record.values,
                0.0,
                true,
                config.gamma as f32,
                config.gae_lambda as f32,
            );
            record.batch.adv = adv;
            record.batch.returns = ret;
            buffers[team].push(&record.batch);
            let (hits, counts) = &mut pending[team];
            count_stages(&record, hits, counts);
        }
        for team in 0..2 {
            if buffers[team].len() < spec.gate {
                continue;
            }
            let stats = learners[team].update_from(&buffers[team], &mut update_rngs[team])?;
            let (hits, counts) = std::mem::take(&mut pending[team]);
            let row = UpdateRow {
                team,
                update: learners[team].updates as usize,
                episode: episode + 1,
                rows_stored: buffers[team].len(),
                new_rows: counts.iter().sum(),
                stats,
                success: [0, 1, 2]
                    .map(|k| (counts[k] > 0).then(|| hits[k] as f64 / counts[k] as f64)),
            };
            on_update(&row);
            log.rows.push(row);
        }
    }
    let per_episode = decisions.map(|d| d as f64 / config.episodes as f64);
    Ok(HighLevel {
        learners,
        log,
        decisions_per_episode: per_episode,
        train_s: started.elapsed().as_secs_f64(),
    })
}
