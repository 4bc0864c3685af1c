//! The high level's per-update log (docs/hrl.md): per team and PPO update the policy's entropy,
//! approximate KL, clip fraction, losses and the decision success per stage of the rows collected
//! since the team's previous update; as CSV and two PNG charts beside the checkpoint.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;
use skillgraph_plot::{style, Chart, Dash, Series};

use crate::mappo::learner::UpdateStats;
use crate::MarlError;

/// The teams' names in the log.
pub const TEAMS: [&str; 2] = ["A", "B"];

/// The CSV's columns, in order.
pub const COLUMNS: [&str; 13] = [
    "team",
    "update",
    "episode",
    "rows_stored",
    "new_rows",
    "entropy",
    "approx_kl",
    "clip_fraction",
    "value_loss",
    "policy_loss",
    "success_stage1",
    "success_stage2",
    "success_stage3",
];

/// One PPO update of one team.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UpdateRow {
    /// 0 = A, 1 = B.
    pub team: usize,
    /// The team's updates so far, this one included.
    pub update: usize,
    /// Episodes run so far.
    pub episode: usize,
    pub rows_stored: usize,
    /// Rows collected since the team's previous update (the rows the success shares count).
    pub new_rows: usize,
    pub stats: UpdateStats,
    /// Share of those rows (sampled decisions) naming the stage's expected skill, per stage; `None`
    /// where the team made no decision in that stage.
    pub success: [Option<f64>; 3],
}

/// One drawn curve: its name, points, palette index and line style.
type Curve = (String, Vec<(f64, f64)>, usize, Dash);
/// A logged figure of an update, by name.
type Metric<'a> = (&'a str, &'a dyn Fn(&UpdateRow) -> Option<f64>);

/// Every update of a training run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct UpdateLog {
    pub rows: Vec<UpdateRow>,
}

impl UpdateLog {
    pub fn to_csv(&self) -> String {
        let mut out = COLUMNS.join(",") + "\n";
        let opt = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.4}"));
        for r in &self.rows {
            let s = &r.stats;
            let _ = writeln!(
                out,
                "{},{},{},{},{},{:.5},{:.6},{:.5},{:.6},{:.6},{},{},{}",
                TEAMS[r.team],
                r.update,
                r.episode,
                r.rows_stored,
                r.new_rows,
                s.entropy,
                s.approx_kl,
                s.clip_fraction,
                s.value_loss,
                s.policy_loss,
                opt(r.success[0]),
                opt(r.success[1]),
                opt(r.success[2]),
            );
        }
        out
    }

    pub fn write_csv(&self, path: &Path) -> Result<(), MarlError> {
        std::fs::write(path, self.to_csv()).map_err(|e| MarlError::io(path, e))
    }

    /// `stem.updates.png` (success per stage and team against the episode) and `stem.entropy.png`
    /// (entropy, approximate KL and clip fraction per team).
    pub fn plot(&self, stem: &Path, title: &str) -> Result<(), MarlError> {
        let points = |team: usize, f: &dyn Fn(&UpdateRow) -> Option<f64>| -> Vec<(f64, f64)> {
            self.rows
                .iter()
                .filter(|r| r.team == team)
                .filter_map(|r| f(r).map(|y| (r.episode as f64, y)))
                .collect()
        };
        let dash = |team: usize| if team == 0 { Dash::Solid } else { Dash::Dashed };
        let mut success: Vec<Curve> = Vec::new();
        for (team, name) in TEAMS.iter().enumerate() {
            for stage in 0..3 {
                let p = points(team, &|r| r.success[stage]);
                if !p.is_empty() {
                    success.push((
                        format!("team {name}, stage {}", stage + 1),
                        p,
                        stage,
                        dash(team),
                    ));
                }
            }
        }
        let mut spread: Vec<Curve> = Vec::new();
        for (team, team_name) in TEAMS.iter().enumerate() {
            let metrics: [Metric<'_>; 3] = [
                ("entropy (nats)", &|r| Some(r.stats.entropy)),
                ("approx. KL", &|r| Some(r.stats.approx_kl)),
                ("clip fraction", &|r| Some(r.stats.clip_fraction)),
            ];
            for (i, (name, f)) in metrics.iter().enumerate() {
                let p = points(team, *f);
                if !p.is_empty() {
                    spread.push((format!("team {team_name}, {name}"), p, i, dash(team)));
                }
            }
        }
        let draw = |path: &Path, y: &str, sub: &str, owned: &[Curve]| {
            let series: Vec<Series<'_>> = owned
                .iter()
                .map(|(n, p, c, d)| Series::new(n, p).color(style::color(*c)).dash(*d))
                .collect();
            Chart::new(title, "episode", y)
                .subtitle(sub)
                .draw(path, &series)
                .map_err(MarlError::from)
        };
        draw(
            &stem.with_extension("updates.png"),
            "decision success (share of sampled decisions)",
            "per PPO update: the rows collected since the team's previous update",
            &success,
        )?;
        draw(
            &stem.with_extension("entropy.png"),
            "per update (mean over its batches)",
            "policy entropy, approximate KL and clip fraction per PPO update",
            &spread,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_csv_has_one_column_per_logged_figure() {
        let log = UpdateLog {
            rows: vec![UpdateRow {
                team: 1,
                update: 3,
                episode: 20,
                rows_stored: 5200,
                new_rows: 310,
                stats: UpdateStats {
                    entropy: 1.25,
                    approx_kl: 0.002,
                    clip_fraction: 0.1,
                    value_loss: 0.5,
                    policy_loss: -0.01,
                    ..UpdateStats::default()
                },
                success: [Some(0.75), None, Some(1.0)],
            }],
        };
        let csv = log.to_csv();
        let mut lines = csv.lines();
        assert_eq!(
            lines.next().unwrap(),
            "team,update,episode,rows_stored,new_rows,entropy,approx_kl,clip_fraction,\
             value_loss,policy_loss,success_stage1,success_stage2,success_stage3"
        );
        let row: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(row.len(), COLUMNS.len());
        assert_eq!(
            row,
            [
                "B",
                "3",
                "20",
                "5200",
                "310",
                "1.25000",
                "0.002000",
                "0.10000",
                "0.500000",
                "-0.010000",
                "0.7500",
                "",
                "1.0000"
            ]
        );
        assert!(lines.next().is_none());
    }
}
