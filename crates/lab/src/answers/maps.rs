//! Decision maps (docs/answers.md): a 2-D slice of each family's box per arena (flocking d_ref ×
//! r_perc, adversarial n_o × r_atta), coloured by the answer — the graph's and the designed
//! similarity's on a raster of queries — beside the outcome-best answer at the atlas's cells.

use std::path::{Path, PathBuf};

use skillgraph_graph::DecisionKind;
use skillgraph_marl::atlas::{Atlas, Axis, FamilyGrid};
use skillgraph_marl::bars::check_metrics;
use skillgraph_plot::{map_chart, Panel, Tile};
use skillgraph_sim::Boundary;

use super::deciders::{Answer, Deciders};

/// Raster of the answer panels: this many queries along each continuous axis.
pub const RASTER: usize = 48;

/// Index of `label` in `labels`, added when new.
fn label_index(labels: &mut Vec<String>, label: String) -> usize {
    labels.iter().position(|l| *l == label).unwrap_or_else(|| {
        labels.push(label);
        labels.len() - 1
    })
}

/// Tile edges of grid values: halfway to each neighbour, the ends at the values themselves.
fn edges(values: &[f64], k: usize) -> (f64, f64) {
    let lo = if k == 0 {
        values[0]
    } else {
        0.5 * (values[k - 1] + values[k])
    };
    let last = values.len() - 1;
    let hi = if k == last {
        values[last]
    } else {
        0.5 * (values[k] + values[k + 1])
    };
    (lo, hi)
}

/// The outcome-best answer at each atlas grid point of `family` in the arena: the best-scoring
/// skill or blend measured there, `refine` where none passes the bar.
fn outcome_panel(atlas: &Atlas, grid: &FamilyGrid, arena: f64, labels: &mut Vec<String>) -> Panel {
    let boundary = Boundary::from_feature(arena).expect("a boundary code");
    let (ax, ay) = (&grid.axes[0], &grid.axes[1]);
    let mut tiles = Vec::new();
    for (i, &x) in ax.values.iter().enumerate() {
        for (j, &y) in ay.values.iter().enumerate() {
            let at = |c: &&skillgraph_marl::atlas::Cell| {
                (c.task[ax.index] - x).abs() < 1e-9 && (c.task[ay.index] - y).abs() < 1e-9
            };
            let best = atlas
                .entries
                .iter()
                .filter(|e| e.family == grid.family && (e.env[0] - arena).abs() < 1e-9)
                .filter_map(|e| e.cells.iter().find(at).map(|c| (e, c)))
                .max_by(|a, b| {
                    a.1.metrics
                        .score(boundary)
                        .total_cmp(&b.1.metrics.score(boundary))
                });
            let label = match best {
                Some((e, c)) if check_metrics(&c.metrics, boundary).passed => Answer {
                    kind: if e.members.len() == 1 {
                        DecisionKind::Select
                    } else {
                        DecisionKind::Blend
                    },
                    members: e
                        .members
                        .iter()
                        .map(|m| (m.skill.clone(), m.weight))
                        .collect(),
                }
                .map_label(),
                _ => "refine".to_string(),
            };
            tiles.push(Tile {
                x: edges(&ax.values, i),
                y: edges(&ay.values, j),
                label: label_index(labels, label),
            });
        }
    }
    Panel {
        title: "outcome-best (atlas cells)".to_string(),
        tiles,
    }
}

/// The query values along an axis with their tiles: [`RASTER`] even steps over the box, or the
/// grid's values for a whole-number feature (the simulator rounds it, so a query between whole
/// numbers asks for nothing a robot team can do).
fn raster(axis: &Axis) -> Vec<(f64, (f64, f64))> {
    if axis.whole {
        return (0..axis.values.len())
            .map(|k| (axis.values[k], edges(&axis.values, k)))
            .collect();
    }
    let (lo, hi) = (axis.values[0], axis.values[axis.values.len() - 1]);
    let step = (hi - lo) / RASTER as f64;
    (0..RASTER)
        .map(|i| {
            let x0 = lo + i as f64 * step;
            (x0 + 0.5 * step, (x0, x0 + step))
        })
        .collect()
}

/// An answer panel: `answer` at a raster of queries over the grid's box.
fn answer_panel(
    title: &str,
    grid: &FamilyGrid,
    nominal: &[f64],
    labels: &mut Vec<String>,
    answer: &dyn Fn(&[f64]) -> anyhow::Result<Answer>,
) -> anyhow::Result<Panel> {
    let (ax, ay) = (&grid.axes[0], &grid.axes[1]);
    let mut tiles = Vec::new();
    for &(x, x_edges) in &raster(ax) {
        for &(y, y_edges) in &raster(ay) {
            let mut task = nominal.to_vec();
            task[ax.index] = x;
            task[ay.index] = y;
            let label = answer(&task)?.map_label();
            tiles.push(Tile {
                x: x_edges,
                y: y_edges,
                label: label_index(labels, label),
            });
        }
    }
    Ok(Panel {
        title: title.to_string(),
        tiles,
    })
}

/// Draws one map per family and arena into `dir`: the graph's answers, the designed
/// similarity's and the outcome-best, side by side.
pub fn draw(deciders: &Deciders<'_>, atlas: &Atlas, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let schema = &deciders.library.schema;
    let mut written = Vec::new();
    for grid in atlas.grids.iter().filter(|g| g.axes.len() == 2) {
        let Some(family) = schema.families.iter().position(|f| f.name == grid.family) else {
            continue;
        };
        let nominal = crate::atlas::nominal_task(deciders.library, &deciders.skills, family)?;
        for (arena, name) in [(1.0, "fixed"), (0.0, "periodic")] {
            let env = [arena, super::QUERY_LENGTH];
            let mut labels = Vec::new();
            let panels = vec![
                answer_panel("graph (shipped model)", grid, &nominal, &mut labels, &|t| {
                    deciders.graph(family, &env, t)
                })?,
                answer_panel("designed similarity", grid, &nominal, &mut labels, &|t| {
                    Ok(deciders.designed(family, &env, t))
                })?,
                outcome_panel(atlas, grid, arena, &mut labels),
            ];
            let path = dir.join(format!("map-{}-{name}.png", grid.family));
            map_chart(
                &path,
                &format!("{} answers, {name} arena (L = 6)", grid.family),
                (&grid.axes[0].feature, &grid.axes[1].feature),
                &panels,
                &labels,
            )?;
            written.push(path);
        }
    }
    Ok(written)
}
