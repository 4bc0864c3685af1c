//! Evaluation metrics (docs/training.md#evaluation): the flocking distance and order metrics over each
//! agent's ≤ n_h nearest neighbours within r_perc (minimum image), and the mean and spread of a
//! figure over episodes.

use std::ops::Range;

use crate::arena::{Arena, Vec2};
use crate::neighbours::{Grid, TopK, NONE};

/// Tolerance of the distance metric, m (docs/training.md#evaluation).
pub const DISTANCE_METRIC_TOLERANCE: f64 = 0.05;

/// Neighbour-based figures of one team at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NeighbourMetrics {
    /// Mean over agents of the mean cosine between its velocity and its neighbours' (0 for an
    /// agent without neighbours).
    pub order: f64,
    /// Mean over agents with neighbours of the mean |d − d_ref| (`None` without d_ref).
    pub distance_error: Option<f64>,
    /// Mean over agents of the fraction of neighbours with |d − d_ref| < 0.05 (0 without
    /// neighbours; `None` without d_ref).
    pub distance_metric: Option<f64>,
}

/// Computes [`NeighbourMetrics`] for the alive agents in `rows` from neighbour slot lists
/// (`stride` slots per row, of which the first `k_team` are teammates) with distances `dist`
/// and unit headings `heading` (so the cosine is a dot product; 0 for a standing agent).
#[allow(clippy::too_many_arguments)]
pub fn neighbour_metrics(
    heading: &[Vec2],
    alive: &[bool],
    rows: Range<usize>,
    nbr: &[u32],
    dist: &[f64],
    stride: usize,
    k_team: usize,
    d_ref: Option<f64>,
) -> NeighbourMetrics {
    let (mut agents, mut with_nbrs) = (0usize, 0usize);
    let (mut order, mut err, mut hits) = (0.0, 0.0, 0.0);
    for i in rows {
        if !alive[i] {
            continue;
        }
        agents += 1;
        let slots = &nbr[i * stride..i * stride + k_team];
        let count = slots.iter().take_while(|&&j| j != NONE).count();
        if count == 0 {
            continue;
        }
        with_nbrs += 1;
        let cos_sum: f64 = slots[..count]
            .iter()
            .map(|&j| heading[i].dot(&heading[j as usize]))
            .sum();
        order += cos_sum / count as f64;
        if let Some(d_ref) = d_ref {
            let (mut err_sum, mut hit) = (0.0, 0usize);
            for &d in &dist[i * stride..i * stride + count] {
                let e = (d - d_ref).abs();
                err_sum += e;
                hit += usize::from(e < DISTANCE_METRIC_TOLERANCE);
            }
            err += err_sum / count as f64;
            hits += hit as f64 / count as f64;
        }
    }
    let per_agent = |x: f64| if agents > 0 { x / agents as f64 } else { 0.0 };
    NeighbourMetrics {
        order: per_agent(order),
        distance_error: d_ref.map(|_| {
            if with_nbrs > 0 {
                err / with_nbrs as f64
            } else {
                0.0
            }
        }),
        distance_metric: d_ref.map(|_| per_agent(hits)),
    }
}

/// The flocking metrics of an arbitrary state (e.g. recorded positions): each agent's ≤ `n_h`
/// nearest neighbours within `r_perc` in `arena` (minimum image when periodic), as the
/// simulator selects them.
pub fn flocking_metrics(
    arena: &Arena,
    pos: &[Vec2],
    vel: &[Vec2],
    d_ref: f64,
    r_perc: f64,
    n_h: usize,
) -> NeighbourMetrics {
    let n = pos.len();
    let alive = vec![true; n];
    let heading: Vec<Vec2> = vel.iter().map(|v| v / (v.norm() + 1e-8)).collect();
    let mut grid = Grid::new(arena, n);
    grid.rebuild(pos, 0..n as u32);
    let mut nbr = vec![NONE; n * n_h];
    let mut dist = vec![0.0; n * n_h];
    let mut top = TopK::new(n_h);
    for i in 0..n {
        top.clear();
        grid.k_nearest(arena, pos[i], i as u32, |_| true, r_perc * r_perc, &mut top);
        for (s, (d2, j)) in top.iter().enumerate() {
            nbr[i * n_h + s] = j;
            dist[i * n_h + s] = d2.sqrt();
        }
    }
    neighbour_metrics(&heading, &alive, 0..n, &nbr, &dist, n_h, n_h, Some(d_ref))
}

/// Mean and (population) standard deviation; (0, 0) for an empty slice.
pub fn mean_std(values: &[f64]) -> (f64, f64) {
    if values.is_empty() {
        return (0.0, 0.0);
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}
