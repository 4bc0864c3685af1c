//! What `skill train` and the other training commands show and write: the progress bar, one line
//! per round and per evaluation, and a finished run's files.

use std::path::Path;

use indicatif::{ProgressBar, ProgressStyle};

use crate::marl::evaluate::Evaluation;
use crate::marl::run::TrainedSkill;
use crate::marl::train::RoundLog;

/// A progress bar over `episodes` showing the latest round's figures.
pub fn progress_bar(episodes: usize, prefix: &str) -> ProgressBar {
    let bar = ProgressBar::new(episodes as u64);
    let style = ProgressStyle::with_template(
        "{prefix} {elapsed_precise} [{bar:30}] {pos}/{len} episodes  {msg}",
    )
    .expect("valid template")
    .progress_chars("=> ");
    bar.set_style(style);
    bar.set_prefix(prefix.to_string());
    bar
}

/// One short line describing a round.
pub fn round_message(log: &RoundLog) -> String {
    let mut msg = format!("reward {:.3}", log.reward);
    if let (Some(e), Some(o)) = (log.distance_error, log.order) {
        msg.push_str(&format!("  |d-d_ref| {e:.3}  order {o:.3}"));
    }
    if let (Some(g), Some(r)) = (log.green_alive, log.red_alive) {
        msg.push_str(&format!("  green {g:.0}  red {r:.0}"));
    }
    if log.critic_loss.is_finite() {
        msg.push_str(&format!("  L_Q {:.3}", log.critic_loss));
    }
    msg
}

/// One line of evaluation figures.
pub fn describe(evaluation: &Evaluation) -> String {
    match evaluation {
        Evaluation::Flocking(f) => format!(
            "flocking, {} episodes × {} steps, last {}: |d-d_ref| {} m ({} d_ref), order {}, distance metric {}, reward {}",
            f.episodes, f.steps, f.window, f.distance_error, f.distance_error_ratio, f.order, f.distance_metric, f.reward
        ),
        Evaluation::Adversarial(a) => format!(
            "adversarial, {} episodes ≤ {} steps vs {} red: win rate {:.2} ({} wins), red alive {}, green alive {}, kills {}, exchange ratio {}, reward {}",
            a.episodes,
            a.steps.unwrap_or(0),
            a.red_model.map_or("?", |m| m.name()),
            a.win_rate,
            a.wins,
            a.red_alive,
            a.green_alive,
            a.kills,
            a.exchange_ratio.map_or("–".to_string(), |x| format!("{x:.3}")),
            a.reward
        ),
    }
}

/// Writes a finished run's files into `dir` as `<stem>.safetensors`, `<stem>.curve.csv` / `.png`.
pub fn write_outputs(
    trained: &TrainedSkill,
    dir: &Path,
    stem: &str,
    title: &str,
) -> anyhow::Result<()> {
    trained
        .skill
        .save(&dir.join(format!("{stem}.safetensors")))?;
    trained
        .curve
        .write_csv(&dir.join(format!("{stem}.curve.csv")))?;
    trained
        .curve
        .plot(&dir.join(format!("{stem}.curve.png")), title)?;
    Ok(())
}
