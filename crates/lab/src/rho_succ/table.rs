//! Table III's results: ρ_succ per scheme, dim and case, the noise axis, the paper's cells beside
//! ours, and their forms (the markdown tables, one figure line each, the PNG, `results.json`).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

use skillgraph_marl::hrl::ProtocolRun;
use skillgraph_plot::{style, Chart, Dash, Series};
use skillgraph_sim::metrics::mean_std;
use skillgraph_sim::scenario::{Case, Stage};

/// The paper's Table III (§V-C), HRL-MAPPO with 2 available skills on the base case, percent:
/// the high end of the range this project could read.
pub const PAPER_MAPPO_DIM2_BASE: f64 = 95.2;
/// The paper's Table III (§V-C), HRL-MAPPO with 12 available skills on `init-num-0.9`, percent:
/// the low end of the range.
pub const PAPER_MAPPO_DIM12_INIT_NUM_09: f64 = 86.8;
/// The paper's Table III (§V-C): the skill graph succeeds in every cell, percent.
pub const PAPER_SKILL_GRAPH: &str = "100";

/// The paper's Table III cells this project could read (percent): the range's two ends.
pub fn paper_cell(dim: usize, case: Case) -> Option<f64> {
    match (dim, case) {
        (2, Case::Base) => Some(PAPER_MAPPO_DIM2_BASE),
        (12, Case::InitNum09) => Some(PAPER_MAPPO_DIM12_INIT_NUM_09),
        _ => None,
    }
}

/// The runs of one scheme per case.
pub type ByCase = BTreeMap<&'static str, Vec<ProtocolRun>>;
/// The runs of one scheme per noise level (base case).
pub type ByNoise = Vec<(f64, Vec<ProtocolRun>)>;

/// Everything Table III measured.
pub struct Table3 {
    pub dims: Vec<usize>,
    pub cases: Vec<Case>,
    pub noise: Vec<f64>,
    /// Per case, the skill graph's runs (the same for every dim).
    pub graph: ByCase,
    pub graph_noise: ByNoise,
    /// Per dim (in `dims` order), every training seed's runs.
    pub mappo: Vec<ByCase>,
    pub mappo_noise: Vec<ByNoise>,
}

/// Mean and population std of per-run ρ_succ.
pub fn stats(runs: &[ProtocolRun]) -> (f64, f64) {
    mean_std(&runs.iter().map(ProtocolRun::rho_succ).collect::<Vec<_>>())
}

/// Mean and population std of per-run ρ_succ of the reference decider (the ideal model) on the
/// same decision points.
pub fn reference_stats(runs: &[ProtocolRun]) -> (f64, f64) {
    mean_std(
        &runs
            .iter()
            .filter_map(ProtocolRun::reference_rho_succ)
            .collect::<Vec<_>>(),
    )
}

/// Per stage (1–3): the share of all the runs' decisions in that stage that succeed (`None`
/// without any).
pub fn stage_shares(runs: &[ProtocolRun]) -> [Option<f64>; 3] {
    Stage::ALL.map(|stage| {
        let (hits, n) = runs
            .iter()
            .flat_map(|r| &r.decisions)
            .filter(|d| d.stage == stage)
            .fold((0usize, 0usize), |(h, n), d| {
                (h + usize::from(d.success), n + 1)
            });
        (n > 0).then(|| hits as f64 / n as f64)
    })
}

/// Per stage (1–3): mean ± std of its steps over the runs that reached it.
fn stage_lengths(runs: &[ProtocolRun]) -> Vec<(usize, f64, f64, usize)> {
    Stage::ALL
        .iter()
        .map(|stage| {
            let steps: Vec<f64> = runs
                .iter()
                .filter_map(|r| r.records.iter().find(|x| x.stage == *stage))
                .map(|x| f64::from(x.steps))
                .collect();
            let (m, s) = mean_std(&steps);
            (stage.number(), m, s, steps.len())
        })
        .collect()
}

fn pct((m, s): (f64, f64)) -> String {
    format!("{:.1} ({:.1})", 100.0 * m, 100.0 * s)
}

impl Table3 {
    /// Table III as markdown: ours and the paper's, per scheme and dim.
    pub fn table(&self) -> String {
        let cases = &self.cases;
        let mut table = String::new();
        let header: Vec<&str> = cases.iter().map(|c| c.name()).collect();
        let _ = writeln!(table, "| scheme | dim | {} |", header.join(" | "));
        let _ = writeln!(table, "|---|---|{}", "---|".repeat(cases.len()));
        for (i, &dim) in self.dims.iter().enumerate() {
            let cells: Vec<String> = cases
                .iter()
                .map(|c| pct(stats(&self.mappo[i][c.name()])))
                .collect();
            let _ = writeln!(
                table,
                "| HRL-MAPPO (ours) | {dim} | {} |",
                cells.join(" | ")
            );
            let cells: Vec<String> = cases
                .iter()
                .map(|&c| paper_cell(dim, c).map_or("–".into(), |v| format!("{v:.1}")))
                .collect();
            let _ = writeln!(
                table,
                "| HRL-MAPPO (paper) | {dim} | {} |",
                cells.join(" | ")
            );
            let cells: Vec<String> = cases
                .iter()
                .map(|c| pct(stats(&self.graph[c.name()])))
                .collect();
            let _ = writeln!(
                table,
                "| skill graph (ours) | {dim} | {} |",
                cells.join(" | ")
            );
            let cells: Vec<String> = cases
                .iter()
                .map(|_| PAPER_SKILL_GRAPH.to_string())
                .collect();
            let _ = writeln!(
                table,
                "| skill graph (paper) | {dim} | {} |",
                cells.join(" | ")
            );
        }
        table
    }

    /// The noise axis as markdown (empty without noise levels).
    pub fn noise_table(&self) -> String {
        let mut noise_table = String::new();
        if self.noise.is_empty() {
            return noise_table;
        }
        let _ = writeln!(
            noise_table,
            "| scheme | dim | {} |",
            self.noise
                .iter()
                .map(|l| format!("±{:.0} %", 100.0 * l))
                .collect::<Vec<_>>()
                .join(" | ")
        );
        let _ = writeln!(noise_table, "|---|---|{}", "---|".repeat(self.noise.len()));
        for (i, &dim) in self.dims.iter().enumerate() {
            let cells: Vec<String> = self.mappo_noise[i]
                .iter()
                .map(|(_, r)| pct(stats(r)))
                .collect();
            let _ = writeln!(
                noise_table,
                "| HRL-MAPPO (observation noise) | {dim} | {} |",
                cells.join(" | ")
            );
        }
        let cells: Vec<String> = self
            .graph_noise
            .iter()
            .map(|(_, r)| pct(stats(r)))
            .collect();
        let _ = writeln!(
            noise_table,
            "| skill graph (query noise) | any | {} |",
            cells.join(" | ")
        );
        let cells: Vec<String> = self
            .graph_noise
            .iter()
            .map(|(_, r)| pct(reference_stats(r)))
            .collect();
        let _ = writeln!(
            noise_table,
            "| ideal model (designed similarity, same queries) | any | {} |",
            cells.join(" | ")
        );
        noise_table
    }

    /// One line per figure: `rho_succ`, `rho_succ_noise` (the skill graph's with the ideal
    /// model's beside it), `rho_succ_stage`, `stage_steps`, `decisions_per_run`.
    pub fn write_lines(&self, out: &mut dyn Write) -> std::io::Result<()> {
        for (i, &dim) in self.dims.iter().enumerate() {
            for &case in &self.cases {
                let (m, s) = stats(&self.mappo[i][case.name()]);
                writeln!(
                    out,
                    "rho_succ scheme=mappo dim={dim} case={case} mean={m:.4} std={s:.4}"
                )?;
                let (m, s) = stats(&self.graph[case.name()]);
                writeln!(
                    out,
                    "rho_succ scheme=skill_graph dim={dim} case={case} mean={m:.4} std={s:.4}"
                )?;
            }
            for (level, r) in &self.mappo_noise[i] {
                let (m, s) = stats(r);
                writeln!(
                    out,
                    "rho_succ_noise scheme=mappo dim={dim} noise={level} mean={m:.4} std={s:.4}"
                )?;
            }
        }
        for (level, r) in &self.graph_noise {
            let (m, s) = stats(r);
            writeln!(
                out,
                "rho_succ_noise scheme=skill_graph noise={level} mean={m:.4} std={s:.4}"
            )?;
            let (m, s) = reference_stats(r);
            writeln!(
                out,
                "rho_succ_noise scheme=ideal noise={level} mean={m:.4} std={s:.4}"
            )?;
        }
        let share = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.4}"));
        let base = Case::Base.name();
        for (i, &dim) in self.dims.iter().enumerate() {
            if let Some(r) = self.mappo[i].get(base) {
                let [a, b, c] = stage_shares(r).map(share);
                writeln!(
                    out,
                    "rho_succ_stage scheme=mappo dim={dim} case={base} noise=0 stage1={a} stage2={b} stage3={c}"
                )?;
            }
            for (level, r) in &self.mappo_noise[i] {
                let [a, b, c] = stage_shares(r).map(share);
                writeln!(
                    out,
                    "rho_succ_stage scheme=mappo dim={dim} case={base} noise={level} stage1={a} stage2={b} stage3={c}"
                )?;
            }
        }
        for (level, r) in &self.graph_noise {
            let [a, b, c] = stage_shares(r).map(share);
            writeln!(
                out,
                "rho_succ_stage scheme=skill_graph case={base} noise={level} stage1={a} stage2={b} stage3={c}"
            )?;
        }
        for &case in &self.cases {
            for (n, m, s, k) in stage_lengths(&self.graph[case.name()]) {
                writeln!(
                    out,
                    "stage_steps scheme=skill_graph case={case} stage={n} mean={m:.1} std={s:.1} runs={k}"
                )?;
            }
        }
        let decisions: usize = self
            .graph
            .values()
            .flatten()
            .map(|r| r.decisions.len())
            .sum();
        writeln!(
            out,
            "decisions_per_run {:.1}",
            decisions as f64 / self.graph.values().map(Vec::len).sum::<usize>().max(1) as f64
        )
    }

    /// ρ_succ against dim: one colour per case, the skill graph solid and HRL-MAPPO dashed.
    pub fn plot(&self, png: &Path) -> anyhow::Result<()> {
        let mut owned: Vec<(String, Vec<(f64, f64)>, usize, Dash)> = Vec::new();
        for (c, &case) in self.cases.iter().enumerate() {
            let v = 100.0 * stats(&self.graph[case.name()]).0;
            owned.push((
                format!("skill graph, {case}"),
                self.dims.iter().map(|&d| (d as f64, v)).collect(),
                c,
                Dash::Solid,
            ));
        }
        for (c, &case) in self.cases.iter().enumerate() {
            owned.push((
                format!("HRL-MAPPO, {case}"),
                self.dims
                    .iter()
                    .enumerate()
                    .map(|(i, &d)| (d as f64, 100.0 * stats(&self.mappo[i][case.name()]).0))
                    .collect(),
                c,
                Dash::Dashed,
            ));
        }
        let series: Vec<Series<'_>> = owned
            .iter()
            .map(|(n, p, c, dash)| Series::new(n, p).color(style::color(*c)).dash(*dash))
            .collect();
        let runs = |by: &ByCase| by.values().map(Vec::len).max().unwrap_or(0);
        let subtitle = format!(
            "mean over {} scenario runs per case (skill graph), {} per case and dim (HRL-MAPPO, all training seeds)",
            runs(&self.graph),
            self.mappo.iter().map(runs).max().unwrap_or(0),
        );
        Chart::new(
            "ρ_succ against available skills: skill graph vs HRL-MAPPO (Table III)",
            "dim (available skills)",
            "ρ_succ (%)",
        )
        .subtitle(&subtitle)
        .integer_x()
        .draw(png, &series)?;
        Ok(())
    }

    /// The `mappo` and `skill_graph` members of `results.json`.
    pub fn json(&self) -> (serde_json::Value, serde_json::Value) {
        use serde_json::json;
        let cell = |runs: &[ProtocolRun]| {
            let (m, s) = stats(runs);
            json!({"mean": m, "std": s, "runs": runs.len()})
        };
        let cases = &self.cases;
        let mappo = json!(self.dims.iter().enumerate().map(|(i, d)| json!({
            "dim": d,
            "cases": cases.iter().map(|c| (c.name(), cell(&self.mappo[i][c.name()]))).collect::<BTreeMap<_, _>>(),
            "noise": self.mappo_noise[i].iter().map(|(l, r)| json!({"level": l, "rho_succ": cell(r)})).collect::<Vec<_>>(),
        })).collect::<Vec<_>>());
        let graph = json!({
            "cases": cases.iter().map(|c| (c.name(), cell(&self.graph[c.name()]))).collect::<BTreeMap<_, _>>(),
            "noise": self.graph_noise.iter().map(|(l, r)| {
                let (m, s) = reference_stats(r);
                json!({"level": l, "rho_succ": cell(r), "ideal": {"mean": m, "std": s}})
            }).collect::<Vec<_>>(),
        });
        (mappo, graph)
    }
}
