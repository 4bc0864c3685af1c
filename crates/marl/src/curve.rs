//! The training curve stored with a skill (docs/training.md#evaluation, docs/model.md#feature-schema): one row per round of the
//! logged quantities, written as CSV and drawn as a reward-per-episode PNG.

use std::fmt::Write as _;
use std::path::Path;

use skillgraph_plot::{style, Chart, Series};

use crate::train::RoundLog;
use crate::MarlError;

/// CSV header of [`Curve::to_csv`].
pub const CSV_HEADER: &str = "episode,reward,reward_std,critic_loss,actor_loss,distance_error,order,green_alive,red_alive,wins,rollout_s,update_s";

/// Rounds of moving average drawn next to the raw reward.
const SMOOTHING: usize = 20;

/// The logged rounds of one training run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Curve {
    pub rounds: Vec<RoundLog>,
}

fn cell(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.6}"),
        _ => String::new(),
    }
}

impl Curve {
    pub fn push(&mut self, log: RoundLog) {
        self.rounds.push(log);
    }

    /// CSV with [`CSV_HEADER`]; empty cells where a figure does not apply.
    pub fn to_csv(&self) -> String {
        let mut out = format!("{CSV_HEADER}\n");
        for r in &self.rounds {
            let _ = writeln!(
                out,
                "{},{},{},{},{},{},{},{},{},{},{:.6},{:.6}",
                r.episode,
                cell(Some(r.reward)),
                cell(Some(r.reward_std)),
                cell(Some(r.critic_loss)),
                cell(Some(r.actor_loss)),
                cell(r.distance_error),
                cell(r.order),
                cell(r.green_alive),
                cell(r.red_alive),
                r.wins.map(|w| w.to_string()).unwrap_or_default(),
                r.rollout_s,
                r.update_s,
            );
        }
        out
    }

    pub fn write_csv(&self, path: &Path) -> Result<(), MarlError> {
        std::fs::write(path, self.to_csv()).map_err(|e| MarlError::io(path, e))
    }

    /// Reward per episode (raw and moving average) as a PNG.
    pub fn plot(&self, path: &Path, title: &str) -> Result<(), MarlError> {
        let raw: Vec<(f64, f64)> = self
            .rounds
            .iter()
            .map(|r| (r.episode as f64, r.reward))
            .collect();
        let smooth: Vec<(f64, f64)> = (0..raw.len())
            .map(|i| {
                let from = (i + 1).saturating_sub(SMOOTHING);
                let w = &raw[from..=i];
                (
                    raw[i].0,
                    w.iter().map(|p| p.1).sum::<f64>() / w.len() as f64,
                )
            })
            .collect();
        let smoothing = format!("moving average ({SMOOTHING} episodes)");
        let series = [
            Series::new("episode reward (per-step mean)", &raw).color(style::GREY),
            Series::new(&smoothing, &smooth).color(style::color(0)),
        ];
        Ok(Chart::new(title, "episode", "reward (per-step mean)").draw(path, &series)?)
    }
}
