//! DBSCAN (Ester et al. 1996) on a cell grid, as the paper's detector uses it (`m_c = [eps, min_points]`).
//!
//! Takes points and `(eps_m, min_points)`; gives a label per point (cluster index, or [`NOISE`]), the
//! core flags and each cluster's members. Semantics as Open3D and scikit-learn: a point is core when at
//! least `min_points` points lie within `eps_m` of it, itself included; clusters are the connected
//! components of core points (edges: core pairs within eps); a non-core point within eps of a core point
//! is a border point of one such core point's cluster (which one, when several, is unspecified); the rest
//! is noise.
//!
//! The fast route, on two grids. The coarse grid (side eps, 27-cell neighbourhoods) decides core points:
//! each point counts the points within eps in its own and the 26 surrounding cells, in branch-free loops
//! over f64 coordinate columns, stopping at min_points (a cell whose whole neighbourhood holds fewer
//! points is skipped without a distance check). The fine grid (side eps/√3, so any two points of one
//! cell are within eps) merges clusters: a cell's core points are one component, a flood fill over
//! cells joins two cells when some core pair across them is within eps, and a border point in a cell
//! with a core point belongs to that cell's cluster. Which work runs depends on the density, measured
//! as points per coarse cell:
//! - sparse (< 12, a LiDAR at metres, and fewer than half the points core): core flags and a
//!   point-level union-find on the coarse grid;
//! - dense (≥ 12, or at least half the points core: a depth camera's surfaces): coarse core flags,
//!   then the fine grid merges cells;
//! - very dense (≥ 60): everything on the fine grid with its shortcuts: a cell of ≥ min_points points
//!   is all core without a distance check, and other points count whole neighbour cells that lie
//!   wholly within eps of them from cell totals, checking points only in the cells the eps-ball cuts.
//!
//! Cells are found by an open-addressing hash of their packed index, then sorted so that a grid
//! column's cells are contiguous; all scratch lives in [`Dbscan`] and is reused from frame to frame.

/// The label of a noise point.
pub const NOISE: i32 = -1;

/// Bits per axis of a packed cell index.
const AXIS_BITS: u32 = 21;
const AXIS_MASK: u64 = (1 << AXIS_BITS) - 1;
/// Cell indices start at least this far from zero so that the ±2 neighbour stencil never goes below
/// zero (a wider stencil pads by its reach).
const PAD: i64 = 2;
mod coarse;
mod fine;
mod range;
mod table;

pub use range::RangeEps;
use table::{CellTable, EMPTY};

/// Mean points per coarse cell from which the fine grid's dense-cell shortcuts decide core points.
const VERY_DENSE: usize = 60;
/// Mean points per coarse cell from which clusters are merged on the fine grid.
const DENSE: usize = 12;

/// Why a cloud cannot be clustered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DbscanError {
    #[error("DBSCAN: eps_m = {eps_m} must be a positive finite number and min_points at least 1")]
    Parameters { eps_m: f64, min_points: usize },
    #[error(
        "DBSCAN: the cloud spans {extent_m:.1} m, more than {max_m:.1} m = 2^21 grid cells of eps/√3"
    )]
    TooLarge { extent_m: f64, max_m: f64 },
    #[error(
        "DBSCAN: an eps-by-range table needs a positive range step and eps values that are positive, \
         finite and non-decreasing with range ({reason})"
    )]
    RangeTable { reason: &'static str },
}

#[inline]
fn unpack(key: u64) -> [i64; 3] {
    [
        (key >> (2 * AXIS_BITS)) as i64,
        ((key >> AXIS_BITS) & AXIS_MASK) as i64,
        (key & AXIS_MASK) as i64,
    ]
}

#[inline]
fn pack(k: [i64; 3]) -> u64 {
    ((k[0] as u64) << (2 * AXIS_BITS)) | ((k[1] as u64) << AXIS_BITS) | k[2] as u64
}

/// Sorts (packed cell index, value) pairs by index: a stable counting sort per axis field, z first
/// (a cloud spans far fewer cells per axis than the 21 bits allow, so each pass has few buckets);
/// a comparison sort when some axis spans more than 2^16 cells. Indices are distinct.
fn sort_by_key_radix(
    pairs: &mut Vec<(u64, u32)>,
    scratch: &mut Vec<(u64, u32)>,
    counts: &mut Vec<u32>,
) {
    let max = pairs.iter().fold([0u64; 3], |m, &(k, _)| {
        let k = unpack(k);
        [0, 1, 2].map(|i| m[i].max(k[i] as u64))
    });
    let bits = max.map(|m| 64 - m.leading_zeros());
    if bits.iter().any(|&b| b > 16) || pairs.len() < 64 {
        pairs.sort_unstable_by_key(|&(k, _)| k);
        return;
    }
    counts.clear();
    counts.resize(1 << bits.iter().max().copied().unwrap_or(0), 0);
    // z, then y, then x: each pass stable, so the last one leaves (x, y, z) order.
    for axis in [2usize, 1, 0] {
        let shift = (2 - axis) as u32 * AXIS_BITS;
        let buckets = 1usize << bits[axis];
        counts[..buckets].fill(0);
        for &(k, _) in pairs.iter() {
            counts[((k >> shift) & AXIS_MASK) as usize] += 1;
        }
        let mut total = 0u32;
        for c in &mut counts[..buckets] {
            let n = *c;
            *c = total;
            total += n;
        }
        // Every slot is written below (the pass is a permutation): no need to clear it first.
        scratch.resize(pairs.len(), (0, 0));
        for &(k, v) in pairs.iter() {
            let slot = &mut counts[((k >> shift) & AXIS_MASK) as usize];
            scratch[*slot as usize] = (k, v);
            *slot += 1;
        }
        std::mem::swap(pairs, scratch);
    }
}

/// Squared distance in f64 of two f32 points (the oracle's metric; the grid computes the same in
/// f64 columns).
#[cfg(test)]
#[inline]
fn dist2(a: &[f32; 3], b: &[f32; 3]) -> f64 {
    let dx = f64::from(a[0]) - f64::from(b[0]);
    let dy = f64::from(a[1]) - f64::from(b[1]);
    let dz = f64::from(a[2]) - f64::from(b[2]);
    dx * dx + dy * dy + dz * dz
}

/// A reusable grid DBSCAN: parameters plus all scratch buffers, so clustering frame after frame does
/// not allocate once the buffers have grown to the largest frame.
#[derive(Debug)]
pub struct Dbscan {
    eps_m: f64,
    min_points: usize,
    /// eps as a function of range ([`Dbscan::with_range_eps`]); `None`: `eps_m` everywhere.
    range_eps: Option<RangeEps>,
    /// The least and largest eps of the current run's points (both `eps_m` with one eps).
    eps_lo: f64,
    eps_hi: f64,
    /// Whether the current run's points have eps of their own (`eps2_in`, `se2`): pairs then use the
    /// larger of their two.
    per_pair: bool,
    /// The current grid's cell side and stencil reach (in cells), whether it is the fine grid, and
    /// the offset of its cell indices from zero.
    cell_m: f64,
    reach: i64,
    fine: bool,
    pad: i64,
    /// Per input point of the current run: its eps², when `per_pair`.
    eps2_in: Vec<f64>,
    /// The cell count of the last call's coarse and fine grids (the hash table's expected size).
    last_cells: [usize; 2],
    origin: [f64; 3],
    // Per input point.
    cell_of: Vec<u32>,
    labels: Vec<i32>,
    core: Vec<bool>,
    // Per cell, by first appearance, then sorted.
    table: CellTable,
    columns: CellTable,
    unsorted_keys: Vec<u64>,
    unsorted_counts: Vec<u32>,
    /// (key, cell) pairs, sorted by key: comparing keys held in place beats looking them up.
    order: Vec<(u64, u32)>,
    order_scratch: Vec<(u64, u32)>,
    radix_counts: Vec<u32>,
    rank: Vec<u32>,
    keys: Vec<u64>,
    start: Vec<u32>,
    cursor: Vec<u32>,
    column_range: Vec<(u32, u32)>,
    cell_lo: Vec<[f64; 3]>,
    nbr_start: Vec<u32>,
    /// Neighbour cells as runs `(first, end)` of consecutive cells (a stencil column's window).
    nbrs: Vec<(u32, u32)>,
    /// Per stencil column of the current cell's column: its window of cells within reach in z.
    stencil_windows: Vec<[u32; 3]>,
    nbr_scratch_cells: Vec<u32>,
    has_core: Vec<bool>,
    /// Per cell, the bounds (lo, hi) of its core points.
    core_bounds: Vec<([f64; 3], [f64; 3])>,
    /// The flood fill's stack of cells.
    cell_stack: Vec<u32>,
    cell_cluster: Vec<i32>,
    // Per point in cell order.
    sorted: Vec<[f32; 3]>,
    // The same as f64 columns, for vectorised distance counts.
    sx: Vec<f64>,
    sy: Vec<f64>,
    sz: Vec<f64>,
    /// Per point in cell order: its eps², when `per_pair`.
    se2: Vec<f64>,
    sorted_index: Vec<u32>,
    sorted_core: Vec<bool>,
    // Column offsets (dx, dy) of the current stencil, nearest first.
    stencil: Vec<(i64, i64)>,
    // Point-level union-find of the sparse path.
    point_parent: Vec<u32>,
    /// The path of the last call: 0 sparse, 1 dense, 2 very dense (for tests).
    path: u8,
    // Clusters' members (input indices, ascending), CSR.
    member_start: Vec<u32>,
    members: Vec<u32>,
    clusters: usize,
    /// The range shells' scratch (`range`).
    shells: range::ShellScratch,
}

impl Dbscan {
    /// A clusterer for neighbourhood radius `eps_m` and `min_points` (itself included).
    pub fn new(eps_m: f64, min_points: usize) -> Result<Self, DbscanError> {
        if !(eps_m.is_finite() && eps_m > 0.0) || min_points == 0 {
            return Err(DbscanError::Parameters { eps_m, min_points });
        }
        Ok(Self {
            eps_m,
            min_points,
            range_eps: None,
            eps_lo: eps_m,
            eps_hi: eps_m,
            per_pair: false,
            cell_m: eps_m,
            reach: PAD,
            fine: true,
            pad: PAD,
            eps2_in: Vec::new(),
            last_cells: [0; 2],
            origin: [0.0; 3],
            cell_of: Vec::new(),
            labels: Vec::new(),
            core: Vec::new(),
            table: CellTable::default(),
            columns: CellTable::default(),
            unsorted_keys: Vec::new(),
            unsorted_counts: Vec::new(),
            order: Vec::new(),
            order_scratch: Vec::new(),
            radix_counts: Vec::new(),
            rank: Vec::new(),
            keys: Vec::new(),
            start: Vec::new(),
            cursor: Vec::new(),
            column_range: Vec::new(),
            cell_lo: Vec::new(),
            nbr_start: Vec::new(),
            nbrs: Vec::new(),
            stencil_windows: Vec::new(),
            nbr_scratch_cells: Vec::new(),
            has_core: Vec::new(),
            core_bounds: Vec::new(),
            cell_stack: Vec::new(),
            cell_cluster: Vec::new(),
            sorted: Vec::new(),
            sx: Vec::new(),
            sy: Vec::new(),
            sz: Vec::new(),
            se2: Vec::new(),
            sorted_index: Vec::new(),
            sorted_core: Vec::new(),
            stencil: Vec::new(),
            point_parent: Vec::new(),
            path: 0,
            member_start: Vec::new(),
            members: Vec::new(),
            clusters: 0,
            shells: range::ShellScratch::default(),
        })
    }

    /// A clusterer whose eps is a function of range, `range_eps` (each point's eps is that of its
    /// own range; a pair of points are neighbours when their distance is at most the larger of
    /// their two eps), with `min_points` (itself included). [`eps_m`](Self::eps_m) is the table's
    /// least eps.
    pub fn with_range_eps(range_eps: RangeEps, min_points: usize) -> Result<Self, DbscanError> {
        let mut d = Self::new(range_eps.min_eps_m(), min_points)?;
        d.range_eps = Some(range_eps);
        Ok(d)
    }

    /// The eps-by-range table, when eps depends on range.
    pub fn range_eps(&self) -> Option<&RangeEps> {
        self.range_eps.as_ref()
    }

    /// The neighbourhood radius, in metres.
    pub fn eps_m(&self) -> f64 {
        self.eps_m
    }

    /// The core threshold (itself included).
    pub fn min_points(&self) -> usize {
        self.min_points
    }

    /// The largest extent of a cloud along any axis that [`cluster`](Self::cluster) accepts, in metres.
    pub fn max_extent_m(&self) -> f64 {
        (AXIS_MASK as i64 - 2 * PAD - 2) as f64 * self.eps_m / 3f64.sqrt() * (1.0 - 1e-9)
    }

    /// Side of the fine grid: slightly below the least eps/√3 so that rounding can never put two
    /// points of one cell beyond any pair's eps.
    fn fine_cell_m(&self) -> f64 {
        self.eps_lo / 3f64.sqrt() * (1.0 - 1e-9)
    }

    /// Selects the grid: fine (least eps/√3, stencil ±2, wider when the largest eps exceeds two
    /// cells) or coarse (slightly above the largest eps, stencil ±1).
    fn use_grid(&mut self, coarse: bool) {
        let (cell_m, reach) = if coarse {
            (self.eps_hi * (1.0 + 1e-9), 1)
        } else {
            let cell_m = self.fine_cell_m();
            (cell_m, PAD.max((self.eps_hi / cell_m).ceil() as i64))
        };
        self.cell_m = cell_m;
        self.fine = !coarse;
        self.pad = PAD.max(reach);
        if self.reach != reach || self.stencil.is_empty() {
            self.reach = reach;
            self.stencil.clear();
            self.stencil
                .extend((-reach..=reach).flat_map(|dx| (-reach..=reach).map(move |dy| (dx, dy))));
            self.stencil.sort_by_key(|&(dx, dy)| dx * dx + dy * dy);
        }
    }

    /// Clusters `points`; returns the number of clusters. Results stay readable through
    /// [`labels`](Self::labels), [`is_core`](Self::is_core) and [`members`](Self::members) until the
    /// next call.
    ///
    /// # Example
    /// ```
    /// use startrack::internals::detect::dbscan::{Dbscan, NOISE};
    /// let mut points: Vec<[f32; 3]> = (0..10).map(|i| [i as f32 * 0.01, 0.0, 0.0]).collect();
    /// points.push([5.0, 5.0, 5.0]);
    /// let mut dbscan = Dbscan::new(0.03, 3).unwrap();
    /// assert_eq!(dbscan.cluster(&points).unwrap(), 1);
    /// assert_eq!(dbscan.labels()[0], 0);
    /// assert_eq!(dbscan.labels()[10], NOISE);
    /// ```
    pub fn cluster(&mut self, points: &[[f32; 3]]) -> Result<usize, DbscanError> {
        if self.range_eps.is_some() {
            return self.cluster_by_range(points);
        }
        self.eps_lo = self.eps_m;
        self.eps_hi = self.eps_m;
        self.per_pair = false;
        self.run(points, None, false)
    }

    /// One grid run over `points` with the current eps (`eps_lo`, `eps_hi`, and with `per_pair`
    /// each point's `eps2_in`): core flags counted, or taken from `given_core` (per input point),
    /// then clusters and labels; with `core_only`, the core flags alone (`core`, no cluster).
    fn run(
        &mut self,
        points: &[[f32; 3]],
        given_core: Option<&[bool]>,
        core_only: bool,
    ) -> Result<usize, DbscanError> {
        self.clusters = 0;
        self.labels.clear();
        self.core.clear();
        self.member_start.clear();
        self.member_start.push(0);
        self.members.clear();
        if points.is_empty() {
            return Ok(0);
        }
        // The fine grid (side eps/√3) pays off when its cells hold many points (dense-cell
        // shortcuts); for sparse clouds its 124-cell neighbourhoods cost more than they save, and a
        // grid of side eps with point-level work is faster.
        // Core flags always come from the coarse grid (side eps, point-level counts in vectorised
        // loops). Clusters of a sparse cloud then come from a point-level union-find there; for a
        // dense one that costs too much, and the fine grid (side eps/√3, where a cell's core points
        // are all within eps of each other) merges whole cells instead.
        self.use_grid(true);
        self.assign_cells(points)?;
        let dense = points.len() >= DENSE * self.unsorted_keys.len();
        let very_dense = points.len() >= VERY_DENSE * self.unsorted_keys.len();
        self.path = u8::from(dense) + u8::from(very_dense);
        if very_dense {
            // Most fine cells hold ≥ min_points points: their shortcuts beat counting.
            self.use_grid(false);
            self.assign_cells(points)?;
            self.sort_cells(points);
            self.find_neighbour_cells();
            match given_core {
                Some(core) => self.set_core_points(core),
                None => self.find_core_points(),
            }
            if core_only {
                self.core_flags_by_input();
                return Ok(0);
            }
            self.merge_cells();
            self.label_points();
            self.build_members();
            return Ok(self.clusters);
        }
        self.sort_cells(points);
        self.find_neighbour_cells();
        match given_core {
            Some(core) => self.set_core_points(core),
            None => self.find_core_points_sparse(),
        }
        if core_only {
            self.core_flags_by_input();
            return Ok(0);
        }
        // Mostly core points make the point-level union-find quadratic in the cell population;
        // merging fine cells is then cheaper even at moderate density.
        let cores = self.sorted_core.iter().filter(|&&c| c).count();
        let dense = dense || 2 * cores >= points.len();
        self.path = self.path.max(u8::from(dense));
        if dense {
            let mut by_input = std::mem::take(&mut self.core);
            by_input.clear();
            by_input.resize(points.len(), false);
            for (pos, &i) in self.sorted_index.iter().enumerate() {
                by_input[i as usize] = self.sorted_core[pos];
            }
            self.use_grid(false);
            self.assign_cells(points)?;
            self.sort_cells(points);
            self.find_neighbour_cells();
            self.has_core.clear();
            self.has_core.resize(self.keys.len(), false);
            self.sorted_core.clear();
            self.sorted_core.resize(points.len(), false);
            for r in 0..self.keys.len() {
                for pos in self.cell_points(r) {
                    let core = by_input[self.sorted_index[pos] as usize];
                    self.sorted_core[pos] = core;
                    self.has_core[r] |= core;
                }
            }
            self.core = by_input;
            self.merge_cells();
            self.label_points();
        } else {
            self.cluster_points_sparse();
        }
        self.build_members();
        Ok(self.clusters)
    }

    /// The label of each input point: its cluster index (0-based), or [`NOISE`].
    pub fn labels(&self) -> &[i32] {
        &self.labels
    }

    /// Whether each input point is a core point.
    pub fn is_core(&self) -> &[bool] {
        &self.core
    }

    /// The number of clusters of the last call.
    pub fn clusters(&self) -> usize {
        self.clusters
    }

    /// The input indices of cluster `k`'s points, ascending (empty when `k` is out of range).
    pub fn members(&self, k: usize) -> &[u32] {
        if k >= self.clusters {
            return &[];
        }
        &self.members[self.member_start[k] as usize..self.member_start[k + 1] as usize]
    }

    /// The bytes reserved by all scratch buffers: constant from frame to frame once they have grown
    /// to the largest frame (what the bounded-memory tests check).
    pub fn reserved_bytes(&self) -> usize {
        use crate::detect::heap_bytes as bytes;
        bytes(&self.cell_of)
            + bytes(&self.labels)
            + bytes(&self.core)
            + bytes(&self.table.slots)
            + bytes(&self.columns.slots)
            + bytes(&self.unsorted_keys)
            + bytes(&self.unsorted_counts)
            + bytes(&self.order)
            + bytes(&self.order_scratch)
            + bytes(&self.radix_counts)
            + bytes(&self.rank)
            + bytes(&self.keys)
            + bytes(&self.start)
            + bytes(&self.cursor)
            + bytes(&self.column_range)
            + bytes(&self.cell_lo)
            + bytes(&self.nbr_start)
            + bytes(&self.nbrs)
            + bytes(&self.stencil_windows)
            + bytes(&self.nbr_scratch_cells)
            + bytes(&self.has_core)
            + bytes(&self.core_bounds)
            + bytes(&self.cell_stack)
            + bytes(&self.cell_cluster)
            + bytes(&self.sorted)
            + bytes(&self.sx)
            + bytes(&self.sy)
            + bytes(&self.sz)
            + bytes(&self.se2)
            + bytes(&self.eps2_in)
            + self.shells.reserved_bytes()
            + bytes(&self.sorted_index)
            + bytes(&self.sorted_core)
            + bytes(&self.stencil)
            + bytes(&self.point_parent)
            + bytes(&self.member_start)
            + bytes(&self.members)
    }

    fn assign_cells(&mut self, points: &[[f32; 3]]) -> Result<(), DbscanError> {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points {
            for i in 0..3 {
                let v = f64::from(p[i]);
                // Plain comparisons, not `f64::min`'s NaN handling: the same bounds (a NaN
                // is left out either way, and fails the extent test below).
                if v < lo[i] {
                    lo[i] = v;
                }
                if v > hi[i] {
                    hi[i] = v;
                }
            }
        }
        let max_cells = (AXIS_MASK as i64 - 2 * self.pad - 1) as f64;
        for i in 0..3 {
            let extent_m = hi[i] - lo[i];
            // NaN cannot arrive (finite f32 inputs), but the comparison also rejects it.
            if (extent_m / self.cell_m).partial_cmp(&max_cells) != Some(std::cmp::Ordering::Less) {
                return Err(DbscanError::TooLarge {
                    extent_m,
                    max_m: max_cells * self.cell_m,
                });
            }
        }
        self.origin = lo;
        // Sized from this grid's cell count of the last call, so a run of similar frames never grows it.
        let grid = usize::from(self.fine);
        self.table
            .reset(self.last_cells[grid].max(points.len() / 16));
        self.unsorted_keys.clear();
        self.unsorted_counts.clear();
        self.cell_of.clear();
        let inv = 1.0 / self.cell_m;
        let mut last_key = EMPTY;
        let mut last_cell = 0u32;
        for p in points {
            // Non-negative, so truncation is the floor (and avoids a libm call without SSE4.1).
            let k = [0, 1, 2].map(|i| ((f64::from(p[i]) - lo[i]) * inv) as i64 + self.pad);
            let key = pack(k);
            if key != last_key {
                let fresh = self.unsorted_keys.len() as u32;
                let (cell, inserted) = self.table.get_or_insert(key, fresh);
                if inserted {
                    self.unsorted_keys.push(key);
                    self.unsorted_counts.push(0);
                }
                last_key = key;
                last_cell = cell;
            }
            self.unsorted_counts[last_cell as usize] += 1;
            self.cell_of.push(last_cell);
        }
        self.last_cells[grid] = self.unsorted_keys.len();
        Ok(())
    }

    fn sort_cells(&mut self, points: &[[f32; 3]]) {
        let cells = self.unsorted_keys.len();
        self.order.clear();
        self.order.extend(
            self.unsorted_keys
                .iter()
                .zip(0..cells as u32)
                .map(|(&k, c)| (k, c)),
        );
        sort_by_key_radix(
            &mut self.order,
            &mut self.order_scratch,
            &mut self.radix_counts,
        );
        // `rank`, `sorted`, the columns and `sorted_index` are permutations written in full
        // below: resized, not cleared, so that a frame does not first zero them.
        self.rank.resize(cells, 0);
        self.keys.clear();
        self.start.clear();
        self.start.push(0);
        let mut total = 0u32;
        for (r, &(key, c)) in self.order.iter().enumerate() {
            self.rank[c as usize] = r as u32;
            self.keys.push(key);
            total += self.unsorted_counts[c as usize];
            self.start.push(total);
        }
        self.cursor.clear();
        self.cursor.extend_from_slice(&self.start[..cells]);
        self.sorted.resize(points.len(), [0.0; 3]);
        for column in [&mut self.sx, &mut self.sy, &mut self.sz] {
            column.resize(points.len(), 0.0);
        }
        self.sorted_index.resize(points.len(), 0);
        for (i, p) in points.iter().enumerate() {
            let r = self.rank[self.cell_of[i] as usize] as usize;
            let pos = self.cursor[r] as usize;
            self.cursor[r] += 1;
            self.sorted[pos] = *p;
            self.sx[pos] = f64::from(p[0]);
            self.sy[pos] = f64::from(p[1]);
            self.sz[pos] = f64::from(p[2]);
            self.sorted_index[pos] = i as u32;
        }
        if self.per_pair {
            self.se2.resize(points.len(), 0.0);
            for (pos, &i) in self.sorted_index.iter().enumerate() {
                self.se2[pos] = self.eps2_in[i as usize];
            }
        }
        // Column (x, y) -> its index; its cells are contiguous in sorted order.
        self.columns.reset(cells);
        self.column_range.clear();
        let mut last_column = EMPTY;
        for (r, &key) in self.keys.iter().enumerate() {
            let column = key >> AXIS_BITS;
            if column != last_column {
                let index = self.column_range.len() as u32;
                self.columns.get_or_insert(column, index);
                self.column_range.push((r as u32, r as u32 + 1));
                last_column = column;
            } else if let Some(range) = self.column_range.last_mut() {
                range.1 = r as u32 + 1;
            }
        }
        self.cell_lo.clear();
        for &key in &self.keys {
            let k = unpack(key);
            self.cell_lo
                .push([0, 1, 2].map(|i| self.origin[i] + (k[i] - self.pad) as f64 * self.cell_m));
        }
    }

    /// Lists each cell's non-empty neighbour cells (the 5×5×5 or 3×3×3 stencil without itself), nearest
    /// columns first so that neighbour counting tends to stop early (a full sort by offset cost more
    /// than it saved).
    ///
    /// Cells of one column come in ascending z, so each stencil column's window of cells within
    /// `reach` in z only slides forward: the windows are kept from cell to cell of a column, and each
    /// neighbour cell is passed at most twice per column instead of searched for per cell.
    fn find_neighbour_cells(&mut self) {
        self.nbr_start.clear();
        self.nbrs.clear();
        self.nbr_start.push(0);
        // Per stencil column: [window start, window end, column end] as cell indices.
        let mut windows = std::mem::take(&mut self.stencil_windows);
        let mut cached_column = EMPTY;
        let reach = self.reach as u64;
        for r in 0..self.keys.len() {
            let key = self.keys[r];
            let own_column = key >> AXIS_BITS;
            if own_column != cached_column {
                let [kx, ky, _] = unpack(key);
                windows.clear();
                for &(dx, dy) in &self.stencil {
                    let column = pack([kx + dx, ky + dy, 0]) >> AXIS_BITS;
                    if let Some(c) = self.columns.get(column) {
                        let (a, b) = self.column_range[c as usize];
                        windows.push([a, a, b]);
                    }
                }
                cached_column = own_column;
            }
            // z ± reach, as keys of any column (the column bits are compared separately below).
            let kz = key & AXIS_MASK;
            let (z_lo, z_hi) = (kz - reach, kz + reach);
            for w in windows.iter_mut() {
                let [mut lo, mut hi, end] = *w;
                while lo < end && self.keys[lo as usize] & AXIS_MASK < z_lo {
                    lo += 1;
                }
                hi = hi.max(lo);
                while hi < end && self.keys[hi as usize] & AXIS_MASK <= z_hi {
                    hi += 1;
                }
                *w = [lo, hi, end];
                let r32 = r as u32;
                if (lo..hi).contains(&r32) {
                    // The own column: all but r itself.
                    if lo < r32 {
                        self.nbrs.push((lo, r32));
                    }
                    if r32 + 1 < hi {
                        self.nbrs.push((r32 + 1, hi));
                    }
                } else if lo < hi {
                    self.nbrs.push((lo, hi));
                }
            }
            self.nbr_start.push(self.nbrs.len() as u32);
        }
        self.stencil_windows = windows;
    }

    /// The squared distances from `p` to the nearest and farthest points of cell `q`'s box.
    #[inline]
    fn box_dist2(&self, p: &[f64; 3], q: usize) -> (f64, f64) {
        let corner = &self.cell_lo[q];
        let (mut near, mut far) = (0.0, 0.0);
        for i in 0..3 {
            let lo = corner[i];
            let hi = lo + self.cell_m;
            let v = p[i];
            let n = if v < lo {
                lo - v
            } else if v > hi {
                v - hi
            } else {
                0.0
            };
            let f = (v - lo).abs().max((hi - v).abs());
            near += n * n;
            far += f * f;
        }
        (near, far)
    }

    fn cell_points(&self, q: usize) -> std::ops::Range<usize> {
        self.start[q] as usize..self.start[q + 1] as usize
    }

    #[inline]
    fn point(&self, j: usize) -> [f64; 3] {
        [self.sx[j], self.sy[j], self.sz[j]]
    }

    /// The number of points of `range` within eps of `p` (a branch-free loop the compiler vectorises).
    #[inline]
    fn count_within(&self, p: &[f64; 3], range: std::ops::Range<usize>, eps2: f64) -> usize {
        let xs = &self.sx[range.clone()];
        let ys = &self.sy[range.clone()];
        let zs = &self.sz[range];
        xs.iter()
            .zip(ys)
            .zip(zs)
            .map(|((x, y), z)| {
                let (dx, dy, dz) = (x - p[0], y - p[1], z - p[2]);
                usize::from(dx * dx + dy * dy + dz * dz <= eps2)
            })
            .sum()
    }

    /// The number of points of `range` that are neighbours of `p`, whose eps² is `eps2`: within
    /// eps of it, or with per-point eps within the larger of the pair's.
    #[inline]
    fn count_near(&self, p: &[f64; 3], range: std::ops::Range<usize>, eps2: f64) -> usize {
        if !self.per_pair {
            return self.count_within(p, range, eps2);
        }
        let xs = &self.sx[range.clone()];
        let ys = &self.sy[range.clone()];
        let zs = &self.sz[range.clone()];
        let es = &self.se2[range];
        xs.iter()
            .zip(ys)
            .zip(zs)
            .zip(es)
            .map(|(((x, y), z), e)| {
                let (dx, dy, dz) = (x - p[0], y - p[1], z - p[2]);
                let pair2 = if *e > eps2 { *e } else { eps2 };
                usize::from(dx * dx + dy * dy + dz * dz <= pair2)
            })
            .sum()
    }

    /// The eps² of the point at sorted position `j`: its own with per-point eps, else `eps2`.
    #[inline]
    fn eps2_of(&self, j: usize, eps2: f64) -> f64 {
        if self.per_pair { self.se2[j] } else { eps2 }
    }

    /// Whether the point at sorted position `s` is a neighbour of `p` (eps² `eps2`) at squared
    /// distance `d2`.
    #[inline]
    fn is_near(&self, s: usize, d2: f64, eps2: f64) -> bool {
        if self.per_pair {
            d2 <= self.se2[s].max(eps2)
        } else {
            d2 <= eps2
        }
    }

    /// The first core point of `range` that is a neighbour of `p` (eps² `eps2`).
    #[inline]
    fn core_within(&self, p: &[f64; 3], range: std::ops::Range<usize>, eps2: f64) -> Option<usize> {
        range.into_iter().find(|&s| {
            let (dx, dy, dz) = (self.sx[s] - p[0], self.sy[s] - p[1], self.sz[s] - p[2]);
            self.sorted_core[s] && self.is_near(s, dx * dx + dy * dy + dz * dz, eps2)
        })
    }

    /// The neighbour cells of `r` as runs of consecutive cells, whose points are consecutive too.
    fn neighbour_runs(&self, r: usize) -> &[(u32, u32)] {
        &self.nbrs[self.nbr_start[r] as usize..self.nbr_start[r + 1] as usize]
    }

    /// The neighbour cells of `r`, one by one.
    fn neighbours(&self, r: usize) -> impl Iterator<Item = usize> + '_ {
        self.neighbour_runs(r)
            .iter()
            .flat_map(|&(a, b)| a as usize..b as usize)
    }

    /// The points of a run of cells.
    fn run_points(&self, (a, b): (u32, u32)) -> std::ops::Range<usize> {
        self.start[a as usize] as usize..self.start[b as usize] as usize
    }

    /// `core` per input point from the grid's `sorted_core`.
    fn core_flags_by_input(&mut self) {
        self.core.clear();
        self.core.resize(self.sorted_index.len(), false);
        for (pos, &i) in self.sorted_index.iter().enumerate() {
            self.core[i as usize] = self.sorted_core[pos];
        }
    }

    /// Each cluster's members (input indices, ascending) from the labels.
    fn build_members(&mut self) {
        // Members per cluster, ascending input index.
        self.member_start.clear();
        self.member_start.resize(self.clusters + 1, 0);
        for &l in &self.labels {
            if l >= 0 {
                self.member_start[l as usize + 1] += 1;
            }
        }
        for k in 0..self.clusters {
            self.member_start[k + 1] += self.member_start[k];
        }
        self.cursor.clear();
        self.cursor
            .extend_from_slice(&self.member_start[..self.clusters]);
        self.members.clear();
        self.members
            .resize(self.member_start[self.clusters] as usize, 0);
        for (i, &l) in self.labels.iter().enumerate() {
            if l >= 0 {
                let c = &mut self.cursor[l as usize];
                self.members[*c as usize] = i as u32;
                *c += 1;
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod tests;
