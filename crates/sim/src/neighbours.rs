//! The shared neighbour pass: a uniform cell grid over the arena (periodic-aware) answering
//! "the K nearest within r" by ring search with partial selection, and "all within r".
//!
//! The grid is rebuilt once per step (a counting sort, no allocation) and serves contacts,
//! observations, rewards, attack geometry and the scripted red targeting (SIM_MARL.md §8.11).

use crate::config::{Boundary, MAX_NEIGHBOURS};
use crate::world::{Arena, Vec2};

/// Marks an empty neighbour slot.
pub const NONE: u32 = u32::MAX;

/// The K best candidates seen so far, sorted by (distance², index): nearest first, ties to the
/// lower agent index (§7.7 Default).
#[derive(Debug, Clone, Copy)]
pub struct TopK {
    k: usize,
    len: usize,
    d2: [f64; MAX_NEIGHBOURS],
    idx: [u32; MAX_NEIGHBOURS],
}

impl TopK {
    pub fn new(k: usize) -> Self {
        assert!(k <= MAX_NEIGHBOURS, "at most {MAX_NEIGHBOURS} neighbours");
        Self {
            k,
            len: 0,
            d2: [0.0; MAX_NEIGHBOURS],
            idx: [NONE; MAX_NEIGHBOURS],
        }
    }

    #[inline]
    pub fn clear(&mut self) {
        self.len = 0;
    }

    #[inline]
    pub fn full(&self) -> bool {
        self.len == self.k
    }

    /// The distance² of the K-th best, once full.
    #[inline]
    pub fn worst(&self) -> f64 {
        self.d2[self.len - 1]
    }

    #[inline]
    pub fn offer(&mut self, d2: f64, j: u32) {
        if self.k == 0 {
            return;
        }
        if self.full() {
            let (wd, wj) = (self.d2[self.len - 1], self.idx[self.len - 1]);
            if d2 > wd || (d2 == wd && j > wj) {
                return;
            }
            self.len -= 1;
        }
        let mut at = self.len;
        while at > 0 && (self.d2[at - 1] > d2 || (self.d2[at - 1] == d2 && self.idx[at - 1] > j)) {
            self.d2[at] = self.d2[at - 1];
            self.idx[at] = self.idx[at - 1];
            at -= 1;
        }
        self.d2[at] = d2;
        self.idx[at] = j;
        self.len += 1;
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// (distance², index) pairs, nearest first.
    pub fn iter(&self) -> impl Iterator<Item = (f64, u32)> + '_ {
        self.d2[..self.len]
            .iter()
            .copied()
            .zip(self.idx[..self.len].iter().copied())
    }
}

/// A uniform grid of `n × n` cells over [−h, h]² holding a subset of the agents.
#[derive(Debug, Clone)]
pub struct Grid {
    n: usize,
    cell: f64,
    inv_cell: f64,
    origin: f64,
    periodic: bool,
    /// `start[c]..start[c + 1]` are cell c's entries in `items` / `pts`.
    start: Vec<u32>,
    items: Vec<u32>,
    pts: Vec<Vec2>,
    scratch: Vec<u32>,
    cursor: Vec<u32>,
}

/// Aim for about this many agents per cell: small enough that the K-nearest search stops after
/// one or two rings, large enough that the cell loop overhead stays low (measured by
/// `skillgraph bench sim`).
const AGENTS_PER_CELL: f64 = 2.0;

impl Grid {
    /// A grid sized for about `expected` agents in `arena`.
    pub fn new(arena: &Arena, expected: usize) -> Self {
        let area = arena.length * arena.length;
        let target = (area * AGENTS_PER_CELL / expected.max(1) as f64).sqrt();
        let n = ((arena.length / target).floor() as usize).clamp(1, 1024);
        let cell = arena.length / n as f64;
        Self {
            n,
            cell,
            inv_cell: 1.0 / cell,
            origin: -arena.half,
            periodic: arena.boundary == Boundary::Periodic,
            start: vec![0; n * n + 1],
            items: Vec::with_capacity(expected),
            pts: Vec::with_capacity(expected),
            scratch: Vec::with_capacity(expected),
            cursor: Vec::with_capacity(n * n),
        }
    }

    /// Cells per side.
    pub fn cells_per_side(&self) -> usize {
        self.n
    }

    #[inline]
    fn coord(&self, x: f64) -> usize {
        // Positions slightly past a spring wall land in the edge cell; `as` saturates NaN to 0.
        (((x - self.origin) * self.inv_cell).floor().max(0.0) as usize).min(self.n - 1)
    }

    /// Rebuilds the grid from the agents `members` at positions `pos` (a counting sort).
    pub fn rebuild(&mut self, pos: &[Vec2], members: impl Iterator<Item = u32> + Clone) {
        let cells = self.n * self.n;
        self.start.fill(0);
        self.scratch.clear();
        for j in members.clone() {
            let p = pos[j as usize];
            let c = self.coord(p.y) * self.n + self.coord(p.x);
            self.scratch.push(c as u32);
            self.start[c + 1] += 1;
        }
        for c in 0..cells {
            self.start[c + 1] += self.start[c];
        }
        let count = self.scratch.len();
        self.items.clear();
        self.items.resize(count, NONE);
        self.pts.clear();
        self.pts.resize(count, Vec2::zeros());
        self.cursor.clear();
        self.cursor.extend_from_slice(&self.start[..cells]);
        for (k, j) in members.enumerate() {
            let c = self.scratch[k] as usize;
            let at = self.cursor[c] as usize;
            self.cursor[c] += 1;
            self.items[at] = j;
            self.pts[at] = pos[j as usize];
        }
    }

    /// The K nearest members (as configured in `top`) with distance² < `r2`, excluding `skip`
    /// and members with `alive[j] == false`; results are added to `top` (not cleared here).
    pub fn k_nearest(
        &self,
        arena: &Arena,
        p: Vec2,
        skip: u32,
        alive: &[bool],
        r2: f64,
        top: &mut TopK,
    ) {
        let n = self.n as i64;
        let cx = self.coord(p.x) as i64;
        let cy = self.coord(p.y) as i64;
        // Distance from p to its own cell's nearest side: every cell of ring ρ ≥ 1 is at least
        // margin + (ρ − 1)·cell away (also through the periodic seam, since ring offsets are
        // the shortest representation of each cell).
        let x0 = self.origin + cx as f64 * self.cell;
        let y0 = self.origin + cy as f64 * self.cell;
        let margin = (p.x - x0)
            .min(x0 + self.cell - p.x)
            .min(p.y - y0)
            .min(y0 + self.cell - p.y)
            .max(0.0);
        let max_ring = if self.periodic {
            n / 2
        } else {
            cx.max(n - 1 - cx).max(cy).max(n - 1 - cy)
        };
        for rho in 0..=max_ring {
            if rho > 0 {
                let bound = margin + (rho - 1) as f64 * self.cell;
                let b2 = bound * bound;
                if b2 >= r2 || (top.full() && top.worst() < b2) {
                    break;
                }
            }
            self.for_ring(cx, cy, rho, |c| {
                let (lo, hi) = (self.start[c] as usize, self.start[c + 1] as usize);
                for at in lo..hi {
                    let j = self.items[at];
                    if j == skip || !alive[j as usize] {
                        continue;
                    }
                    let d = arena.delta(p, self.pts[at]);
                    let d2 = d.x * d.x + d.y * d.y;
                    if d2 < r2 {
                        top.offer(d2, j);
                    }
                }
            });
        }
    }

    /// Calls `f(j, distance², p_j − p)` for every member within distance < `radius` of `p`
    /// (minimum image when periodic), self included if it is a member.
    #[inline]
    pub fn for_each_within(
        &self,
        arena: &Arena,
        p: Vec2,
        radius: f64,
        mut f: impl FnMut(u32, f64, Vec2),
    ) {
        let r2 = radius * radius;
        let (x_first, x_count) = self.span(p.x, radius);
        let (y_first, y_count) = self.span(p.y, radius);
        let n = self.n as i64;
        for ky in 0..y_count {
            let cy = (y_first + ky).rem_euclid(n) as usize;
            for kx in 0..x_count {
                let cx = (x_first + kx).rem_euclid(n) as usize;
                let c = cy * self.n + cx;
                for at in self.start[c] as usize..self.start[c + 1] as usize {
                    let d = arena.delta(p, self.pts[at]);
                    let d2 = d.x * d.x + d.y * d.y;
                    if d2 < r2 {
                        f(self.items[at], d2, d);
                    }
                }
            }
        }
    }

    /// First cell index (possibly negative or ≥ n on a periodic arena) and number of cells
    /// covering [x − r, x + r] along one axis, each cell at most once.
    #[inline]
    fn span(&self, x: f64, r: f64) -> (i64, i64) {
        let n = self.n as i64;
        let lo = ((x - r - self.origin) * self.inv_cell).floor() as i64;
        let hi = ((x + r - self.origin) * self.inv_cell).floor() as i64;
        if self.periodic {
            (lo, (hi - lo + 1).min(n))
        } else {
            let (lo, hi) = (lo.max(0), hi.min(n - 1));
            (lo, (hi - lo + 1).max(0))
        }
    }

    /// Visits the cells at Chebyshev ring `rho` around (cx, cy), each cell of the grid exactly
    /// once over all rings (periodic offsets in [−⌊n/2⌋, n − 1 − ⌊n/2⌋]).
    #[inline]
    fn for_ring(&self, cx: i64, cy: i64, rho: i64, mut f: impl FnMut(usize)) {
        let n = self.n as i64;
        let (xlo, xhi, ylo, yhi) = if self.periodic {
            let lo = -(n / 2);
            let hi = n - 1 - n / 2;
            (lo.max(-rho), hi.min(rho), lo.max(-rho), hi.min(rho))
        } else {
            (
                (-rho).max(-cx),
                rho.min(n - 1 - cx),
                (-rho).max(-cy),
                rho.min(n - 1 - cy),
            )
        };
        let cell = |dx: i64, dy: i64| -> usize {
            let x = (cx + dx).rem_euclid(n);
            let y = (cy + dy).rem_euclid(n);
            (y * n + x) as usize
        };
        for dy in ylo..=yhi {
            if dy.abs() == rho {
                for dx in xlo..=xhi {
                    f(cell(dx, dy));
                }
            } else {
                if -rho >= xlo {
                    f(cell(-rho, dy));
                }
                if rho <= xhi && rho != 0 {
                    f(cell(rho, dy));
                }
            }
        }
    }
}
