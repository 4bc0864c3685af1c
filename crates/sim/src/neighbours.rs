//! The shared neighbour pass: a uniform cell grid over the arena (periodic-aware) answering
//! "the K nearest within r" by ring search with partial selection, and "all within r".
//!
//! The grid is rebuilt once per step (a counting sort, no allocation) and serves contacts,
//! observations, rewards, attack geometry and the scripted red targeting (docs/simulator.md#design).

use crate::arena::{Arena, Vec2};
use crate::config::{Boundary, MAX_NEIGHBOURS};

/// Marks an empty neighbour slot.
pub const NONE: u32 = u32::MAX;

/// The K best candidates seen so far, sorted by (distance², index): nearest first, ties to the
/// lower agent index (docs/simulator.md#observation-and-action Default).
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

    /// Candidates farther than this (distance²) cannot enter: the K-th best once full, else `r2`.
    #[inline]
    pub fn limit(&self, r2: f64) -> f64 {
        if self.len == self.k && self.k > 0 {
            self.d2[self.len - 1]
        } else {
            r2
        }
    }

    /// Offers candidate `j` at distance² `d2` (each candidate at most once per search).
    #[inline]
    pub fn offer(&mut self, d2: f64, j: u32) {
        let mut at = self.len;
        if at == self.k {
            if at == 0 {
                return;
            }
            let (wd, wj) = (self.d2[at - 1], self.idx[at - 1]);
            if d2 > wd || (d2 == wd && j > wj) {
                return;
            }
            at -= 1;
        } else {
            self.len += 1;
        }
        // Insertion: shift worse entries up one slot.
        while at > 0 {
            let (pd, pj) = (self.d2[at - 1], self.idx[at - 1]);
            if pd < d2 || (pd == d2 && pj < j) {
                break;
            }
            self.d2[at] = pd;
            self.idx[at] = pj;
            at -= 1;
        }
        self.d2[at] = d2;
        self.idx[at] = j;
    }

    pub fn len(&self) -> usize {
        self.len
    }

    /// K.
    pub fn capacity(&self) -> usize {
        self.k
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

    #[inline]
    fn coord(&self, x: f64) -> usize {
        // Positions slightly past a spring wall land in the edge cell; `as` saturates NaN to 0.
        // Truncation is the floor for t ≥ 0; below 0 (or NaN) it is cell 0 either way.
        let t = (x - self.origin) * self.inv_cell;
        if t > 0.0 {
            (t as usize).min(self.n - 1)
        } else {
            0
        }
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
    /// and members for which `accept` is false; results are added to `top` (not cleared here).
    ///
    /// Cells are visited in Chebyshev rings around p's cell, nearest ring first; the search
    /// stops once no unvisited cell can hold a better candidate. Ring offsets are the shortest
    /// representation of each cell, so the gap bounds below also hold through the periodic seam.
    pub fn k_nearest(
        &self,
        arena: &Arena,
        p: Vec2,
        skip: u32,
        accept: impl Fn(u32) -> bool,
        r2: f64,
        top: &mut TopK,
    ) {
        self.k_nearest_from(0, arena, p, skip, accept, r2, top);
    }

    /// [`Grid::k_nearest`] over the rings `first_ring..` only: after [`Grid::for_each_near_pair`]
    /// has offered the 3×3 block around p's cell, `first_ring = 2` completes the search (and
    /// returns at once when the block already holds the answer).
    #[allow(clippy::too_many_arguments)]
    pub fn k_nearest_from(
        &self,
        first_ring: i64,
        arena: &Arena,
        p: Vec2,
        skip: u32,
        accept: impl Fn(u32) -> bool,
        r2: f64,
        top: &mut TopK,
    ) {
        let n = self.n as i64;
        let c = self.cell;
        let cx = self.coord(p.x) as i64;
        let cy = self.coord(p.y) as i64;
        let x0 = self.origin + cx as f64 * c;
        let y0 = self.origin + cy as f64 * c;
        // Distances from p to its own cell's sides (0 if p lies past a spring wall).
        let (left, right) = ((p.x - x0).max(0.0), (x0 + c - p.x).max(0.0));
        let (below, above) = ((p.y - y0).max(0.0), (y0 + c - p.y).max(0.0));
        // The nearest a cell at offset d along one axis can be. On an even periodic grid the
        // offset −n/2 is also +n/2: that cell borders p's cell on both sides.
        let both_ways = if self.periodic && n % 2 == 0 {
            -(n / 2)
        } else {
            i64::MIN
        };
        let gap = |d: i64, low: f64, high: f64| match d {
            0 => 0.0,
            d if d > 0 => high + (d - 1) as f64 * c,
            d if d == both_ways => low.min(high) + (-d - 1) as f64 * c,
            d => low + (-d - 1) as f64 * c,
        };
        let margin = left.min(right).min(below).min(above);
        let ((ox_lo, ox_hi), (oy_lo, oy_hi)) = if self.periodic {
            ((-(n / 2), n - 1 - n / 2), (-(n / 2), n - 1 - n / 2))
        } else {
            ((-cx, n - 1 - cx), (-cy, n - 1 - cy))
        };
        let max_ring = (-ox_lo).max(ox_hi).max(-oy_lo).max(oy_hi);
        for rho in first_ring..=max_ring {
            if rho > 0 {
                // Every cell of ring ρ is at least margin + (ρ − 1)·cell away.
                let bound = margin + (rho - 1) as f64 * c;
                if bound * bound >= top.limit(r2) {
                    break;
                }
            }
            let (xlo, xhi) = ((-rho).max(ox_lo), rho.min(ox_hi));
            for dy in (-rho).max(oy_lo)..=rho.min(oy_hi) {
                let gy = gap(dy, below, above);
                if gy * gy >= top.limit(r2) {
                    continue;
                }
                let row = (wrap_index(cy + dy, n) * n) as usize;
                if dy.abs() == rho {
                    // A full row of the ring: one or two contiguous runs of cells.
                    let (a, b) = (cx + xlo, cx + xhi);
                    if a < 0 {
                        self.scan(
                            row + (a + n) as usize,
                            row + n as usize - 1,
                            arena,
                            p,
                            skip,
                            &accept,
                            r2,
                            top,
                        );
                        self.scan(row, row + b as usize, arena, p, skip, &accept, r2, top);
                    } else if b >= n {
                        self.scan(
                            row + a as usize,
                            row + n as usize - 1,
                            arena,
                            p,
                            skip,
                            &accept,
                            r2,
                            top,
                        );
                        self.scan(
                            row,
                            row + (b - n) as usize,
                            arena,
                            p,
                            skip,
                            &accept,
                            r2,
                            top,
                        );
                    } else {
                        self.scan(
                            row + a as usize,
                            row + b as usize,
                            arena,
                            p,
                            skip,
                            &accept,
                            r2,
                            top,
                        );
                    }
                } else {
                    for dx in [-rho, rho] {
                        if dx < xlo || dx > xhi {
                            continue;
                        }
                        let gx = gap(dx, left, right);
                        if gx * gx + gy * gy < top.limit(r2) {
                            let cell = row + wrap_index(cx + dx, n) as usize;
                            self.scan(cell, cell, arena, p, skip, &accept, r2, top);
                        }
                    }
                }
            }
        }
    }

    /// Offers every accepted member of cells `first..=last` (consecutive in memory) to `top`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn scan(
        &self,
        first: usize,
        last: usize,
        arena: &Arena,
        p: Vec2,
        skip: u32,
        accept: &impl Fn(u32) -> bool,
        r2: f64,
        top: &mut TopK,
    ) {
        let range = self.start[first] as usize..self.start[last + 1] as usize;
        let mut limit = top.limit(r2);
        for (q, &j) in self.pts[range.clone()].iter().zip(&self.items[range]) {
            let d = arena.delta(p, *q);
            let d2 = d.x * d.x + d.y * d.y;
            if d2 <= limit && d2 < r2 && j != skip && accept(j) {
                top.offer(d2, j);
                limit = top.limit(r2);
            }
        }
    }

    /// Whether [`Grid::for_each_near_pair`] applies: the 3×3 cells around any cell are distinct
    /// (a periodic grid needs at least 3 cells per side).
    pub fn has_distinct_blocks(&self) -> bool {
        !self.periodic || self.n >= 3
    }

    /// The cell at offset (dx, dy) ∈ [−1, 1]² from cell (x, y), if it exists.
    #[inline]
    fn neighbour_cell(&self, x: i64, y: i64, dx: i64, dy: i64) -> Option<usize> {
        let n = self.n as i64;
        let (mut nx, mut ny) = (x + dx, y + dy);
        if self.periodic {
            nx = wrap_index(nx, n);
            ny = wrap_index(ny, n);
        } else if nx < 0 || ny < 0 || nx >= n || ny >= n {
            return None;
        }
        Some((ny * n + nx) as usize)
    }

    /// Calls `f(i, j, distance²)` once for every unordered pair of distinct members whose cells
    /// are at most one cell apart (Chebyshev) and whose distance² is below `r2`: the symmetric
    /// half of the K-nearest search, each distance computed once for both agents. Needs
    /// [`Grid::has_distinct_blocks`].
    pub fn for_each_near_pair(&self, arena: &Arena, r2: f64, mut f: impl FnMut(u32, u32, f64)) {
        debug_assert!(self.has_distinct_blocks());
        // Each unordered pair of neighbouring cells once: self, E, NE, N, NW.
        const HALF: [(i64, i64); 4] = [(1, 0), (1, 1), (0, 1), (-1, 1)];
        let n = self.n as i64;
        for y in 0..n {
            for x in 0..n {
                let c = (y * n + x) as usize;
                let own = self.start[c] as usize..self.start[c + 1] as usize;
                for a in own.clone() {
                    for b in a + 1..own.end {
                        let d = arena.delta(self.pts[a], self.pts[b]);
                        let d2 = d.x * d.x + d.y * d.y;
                        if d2 < r2 {
                            f(self.items[a], self.items[b], d2);
                        }
                    }
                }
                for (dx, dy) in HALF {
                    if let Some(c2) = self.neighbour_cell(x, y, dx, dy) {
                        self.cell_pairs(self, own.clone(), c2, arena, r2, &mut f);
                    }
                }
            }
        }
    }

    /// Calls `f(i, j, distance²)` once for every member i of this grid and member j of `other`
    /// (same geometry) whose cells are at most one apart, with distance² below `r2`.
    pub fn for_each_near_cross_pair(
        &self,
        other: &Grid,
        arena: &Arena,
        r2: f64,
        mut f: impl FnMut(u32, u32, f64),
    ) {
        debug_assert!(self.has_distinct_blocks() && self.n == other.n);
        let n = self.n as i64;
        for y in 0..n {
            for x in 0..n {
                let c = (y * n + x) as usize;
                let own = self.start[c] as usize..self.start[c + 1] as usize;
                if own.is_empty() {
                    continue;
                }
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        if let Some(c2) = self.neighbour_cell(x, y, dx, dy) {
                            self.cell_pairs(other, own.clone(), c2, arena, r2, &mut f);
                        }
                    }
                }
            }
        }
    }

    /// All pairs between entries `own` of this grid and cell `c2` of `other`.
    #[inline(always)]
    fn cell_pairs(
        &self,
        other: &Grid,
        own: std::ops::Range<usize>,
        c2: usize,
        arena: &Arena,
        r2: f64,
        f: &mut impl FnMut(u32, u32, f64),
    ) {
        let theirs = other.start[c2] as usize..other.start[c2 + 1] as usize;
        if theirs.is_empty() {
            return;
        }
        for a in own {
            let (pa, ia) = (self.pts[a], self.items[a]);
            for (q, &ib) in other.pts[theirs.clone()]
                .iter()
                .zip(&other.items[theirs.clone()])
            {
                let d = arena.delta(pa, *q);
                let d2 = d.x * d.x + d.y * d.y;
                if d2 < r2 {
                    f(ia, ib, d2);
                }
            }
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
            let cy = wrap_index(y_first + ky, n) as usize;
            for kx in 0..x_count {
                let cx = wrap_index(x_first + kx, n) as usize;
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
        let lo = floor_i64((x - r - self.origin) * self.inv_cell);
        let hi = floor_i64((x + r - self.origin) * self.inv_cell);
        if self.periodic {
            let count = hi.saturating_sub(lo).saturating_add(1);
            if count >= n {
                (0, n)
            } else {
                (lo, count)
            }
        } else {
            // Members past a spring wall sit in the edge cell: clamp both ends into the grid.
            let (lo, hi) = (lo.clamp(0, n - 1), hi.clamp(0, n - 1));
            (lo, hi - lo + 1)
        }
    }
}

/// `i mod n` for `i` in (−n, 2n): a compare instead of an integer division.
#[inline]
fn wrap_index(i: i64, n: i64) -> i64 {
    if i < 0 {
        i + n
    } else if i >= n {
        i - n
    } else {
        i
    }
}

/// ⌊v⌋ without a libm call (x86-64 without SSE4.1 has no rounding instruction).
#[inline]
fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    if (t as f64) > v {
        // Saturates at i64::MIN for v far below (huge arenas, runaway positions).
        t.saturating_sub(1)
    } else {
        t
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn brute_force(
        arena: &Arena,
        pos: &[Vec2],
        p: Vec2,
        skip: u32,
        k: usize,
        r2: f64,
    ) -> Vec<(f64, u32)> {
        let mut all: Vec<(f64, u32)> = (0..pos.len() as u32)
            .filter(|&j| j != skip)
            .map(|j| {
                let d = arena.delta(p, pos[j as usize]);
                (d.x * d.x + d.y * d.y, j)
            })
            .filter(|&(d2, _)| d2 < r2)
            .collect();
        all.sort_by(|a, b| a.partial_cmp(b).unwrap());
        all.truncate(k);
        all
    }

    fn points(max: usize) -> impl Strategy<Value = (bool, f64, Vec<(f64, f64)>)> {
        (
            any::<bool>(),
            1.0..12.0f64,
            prop::collection::vec((-0.52..0.52f64, -0.52..0.52f64), 1..max),
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        #[test]
        fn k_nearest_equals_brute_force((periodic, length, raw) in points(120), k in 1usize..8, r_frac in 0.05..1.5f64) {
            let boundary = if periodic { Boundary::Periodic } else { Boundary::Fixed };
            let arena = Arena::new(boundary, length);
            // Fixed arenas: a few points lie just past the walls, as spring walls allow.
            let pos: Vec<Vec2> = raw.iter().map(|&(x, y)| Vec2::new(x * length, y * length)).map(|mut p| { arena.wrap(&mut p); p }).collect();
            let mut grid = Grid::new(&arena, pos.len());
            grid.rebuild(&pos, 0..pos.len() as u32);
            let r2 = (r_frac * length).powi(2);
            let mut top = TopK::new(k);
            for i in 0..pos.len() {
                top.clear();
                grid.k_nearest(&arena, pos[i], i as u32, |_| true, r2, &mut top);
                let got: Vec<(f64, u32)> = top.iter().collect();
                prop_assert_eq!(got, brute_force(&arena, &pos, pos[i], i as u32, k, r2));
            }
        }

        #[test]
        fn for_each_within_finds_exactly_the_close_members((periodic, length, raw) in points(80), r_frac in 0.01..0.8f64) {
            let boundary = if periodic { Boundary::Periodic } else { Boundary::Fixed };
            let arena = Arena::new(boundary, length);
            let pos: Vec<Vec2> = raw.iter().map(|&(x, y)| Vec2::new(x * length, y * length)).map(|mut p| { arena.wrap(&mut p); p }).collect();
            let mut grid = Grid::new(&arena, pos.len());
            grid.rebuild(&pos, 0..pos.len() as u32);
            let radius = r_frac * length;
            for p in &pos {
                let mut got = Vec::new();
                grid.for_each_within(&arena, *p, radius, |j, d2, _| got.push((d2, j)));
                got.sort_by(|a, b| a.partial_cmp(b).unwrap());
                prop_assert_eq!(got, brute_force(&arena, &pos, *p, NONE, usize::MAX, radius * radius));
            }
        }
    }

    #[test]
    fn ties_go_to_the_lower_index() {
        let mut top = TopK::new(2);
        for j in [7, 3, 5, 1] {
            top.offer(1.0, j);
        }
        assert_eq!(top.iter().collect::<Vec<_>>(), vec![(1.0, 1), (1.0, 3)]);
    }

    #[test]
    fn members_subset_only() {
        let arena = Arena::new(Boundary::Fixed, 4.0);
        let pos = vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(0.1, 0.0),
            Vec2::new(0.2, 0.0),
        ];
        let mut grid = Grid::new(&arena, 3);
        grid.rebuild(&pos, [0u32, 2].into_iter());
        let mut top = TopK::new(3);
        grid.k_nearest(&arena, pos[0], 0, |_| true, 100.0, &mut top);
        assert_eq!(top.iter().map(|e| e.1).collect::<Vec<_>>(), vec![2]);
    }
}
