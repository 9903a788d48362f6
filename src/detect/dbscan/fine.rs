//! The fine grid's work (cells of side eps/√3, any two points of one cell within eps): core points with
//! the dense-cell and whole-cell shortcuts, cell merging by flood fill, and labels.

use super::{Dbscan, NOISE};

impl Dbscan {
    /// Core flags on the fine grid: dense cells are all core; other points count whole neighbour cells
    /// wholly within eps from their totals and check points only where the eps-ball cuts a cell.
    pub(super) fn find_core_points(&mut self) {
        let eps2 = self.eps_lo * self.eps_lo;
        // Margins against rounding at cell boundaries (relative 1e-9, far above f64 error). A cell
        // lies wholly within reach when within the point's own eps (no pair's eps is smaller), and
        // out of reach when beyond the largest.
        let near_eps2 = self.eps_hi * self.eps_hi * (1.0 + 1e-9);
        let min_points = self.min_points;
        let mut core = self.take_cleared_core_flags();
        for r in 0..self.keys.len() {
            let own = self.cell_points(r);
            if own.len() >= min_points {
                core[own.clone()].fill(true);
                self.has_core[r] = true;
                continue;
            }
            // Even all points of all neighbour cells are too few: no core point here.
            let reachable: usize = own.len()
                + self
                    .neighbour_runs(r)
                    .iter()
                    .map(|&w| self.run_points(w).len())
                    .sum::<usize>();
            if reachable < min_points {
                continue;
            }
            for j in own.clone() {
                let p = self.point(j);
                let own2 = self.eps2_of(j, eps2);
                let far_eps2 = own2 * (1.0 - 1e-9);
                let mut count = own.len();
                for q in self.neighbours(r) {
                    if count >= min_points {
                        break;
                    }
                    let cell = self.cell_points(q);
                    if cell.len() <= 2 {
                        // Checking one or two points costs less than the box test.
                        count += self.count_near(&p, cell, own2);
                        continue;
                    }
                    let (near, far) = self.box_dist2(&p, q);
                    if far <= far_eps2 {
                        count += cell.len();
                    } else if near <= near_eps2 {
                        count += self.count_near(&p, cell, own2);
                    }
                }
                if count >= min_points {
                    core[j] = true;
                    self.has_core[r] = true;
                }
            }
        }
        self.sorted_core = core;
    }

    pub(super) fn find_root(parent: &mut [u32], mut a: u32) -> u32 {
        while parent[a as usize] != a {
            let up = parent[parent[a as usize] as usize];
            parent[a as usize] = up;
            a = up;
        }
        a
    }

    /// True when some core point of cell `a` lies within eps of some core point of cell `b`.
    pub(super) fn cores_touch(&self, a: usize, b: usize) -> bool {
        let eps2 = self.eps_lo * self.eps_lo;
        let near_eps2 = self.eps_hi * self.eps_hi * (1.0 + 1e-9);
        for i in self.cell_points(a) {
            if !self.sorted_core[i] {
                continue;
            }
            let p = self.point(i);
            let own2 = self.eps2_of(i, eps2);
            let (lo, hi) = &self.core_bounds[b];
            let gap2: f64 = (0..3)
                .map(|k| {
                    let g = positive_gap(lo[k] - p[k], p[k] - hi[k]);
                    g * g
                })
                .sum();
            if gap2 > near_eps2 {
                continue;
            }
            if self.core_within(&p, self.cell_points(b), own2).is_some() {
                return true;
            }
        }
        false
    }

    /// The squared distance between the core-point bounds of cells `a` and `b`.
    pub(super) fn bounds_dist2(&self, a: usize, b: usize) -> f64 {
        let ((alo, ahi), (blo, bhi)) = (&self.core_bounds[a], &self.core_bounds[b]);
        (0..3)
            .map(|i| {
                let gap = positive_gap(blo[i] - ahi[i], alo[i] - bhi[i]);
                gap * gap
            })
            .sum()
    }

    pub(super) fn merge_cells(&mut self) {
        let cells = self.keys.len();
        let mut bounds = std::mem::take(&mut self.core_bounds);
        bounds.clear();
        for r in 0..cells {
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            if self.has_core[r] {
                for j in self.cell_points(r) {
                    if self.sorted_core[j] {
                        let p = self.point(j);
                        for i in 0..3 {
                            if p[i] < lo[i] {
                                lo[i] = p[i];
                            }
                            if p[i] > hi[i] {
                                hi[i] = p[i];
                            }
                        }
                    }
                }
            }
            bounds.push((lo, hi));
        }
        self.core_bounds = bounds;
        let near_eps2 = self.eps_hi * self.eps_hi * (1.0 + 1e-9);
        // Clusters are the components of the core cells, edges between cells whose core points
        // touch: a flood fill from each unreached core cell in sorted order, so cluster indices go in
        // sorted cell order. A neighbour already reached costs one load (a union-find pays a root
        // search per neighbour pair).
        let mut cluster = std::mem::take(&mut self.cell_cluster);
        cluster.clear();
        cluster.resize(cells, NOISE);
        let mut stack = std::mem::take(&mut self.cell_stack);
        stack.clear();
        let mut clusters = 0i32;
        for a in 0..cells {
            if !self.has_core[a] || cluster[a] != NOISE {
                continue;
            }
            cluster[a] = clusters;
            stack.push(a as u32);
            while let Some(c) = stack.pop() {
                let c = c as usize;
                for &(first, end) in self.neighbour_runs(c) {
                    for b in (first..end).map(|b| b as usize) {
                        if self.has_core[b]
                            && cluster[b] == NOISE
                            && self.bounds_dist2(c, b) <= near_eps2
                            && self.cores_touch(c, b)
                        {
                            cluster[b] = clusters;
                            stack.push(b as u32);
                        }
                    }
                }
            }
            clusters += 1;
        }
        self.cell_cluster = cluster;
        self.cell_stack = stack;
        self.clusters = clusters as usize;
    }

    pub(super) fn label_points(&mut self) {
        let eps2 = self.eps_lo * self.eps_lo;
        let near_eps2 = self.eps_hi * self.eps_hi * (1.0 + 1e-9);
        let n = self.sorted.len();
        let mut labels = std::mem::take(&mut self.labels);
        labels.clear();
        labels.resize(n, NOISE);
        let mut core = std::mem::take(&mut self.core);
        core.clear();
        core.resize(n, false);
        let mut around = std::mem::take(&mut self.nbr_scratch_cells);
        for r in 0..self.keys.len() {
            if !self.has_core[r] {
                around.clear();
                around.extend(self.neighbours(r).map(|q| q as u32));
            }
            for j in self.cell_points(r) {
                let i = self.sorted_index[j] as usize;
                core[i] = self.sorted_core[j];
                if self.has_core[r] {
                    // Core, or a border point within eps of its own cell's core points.
                    labels[i] = self.cell_cluster[r];
                    continue;
                }
                let p = self.point(j);
                let own2 = self.eps2_of(j, eps2);
                for &q in &around {
                    let q = q as usize;
                    if !self.has_core[q] || self.box_dist2(&p, q).0 > near_eps2 {
                        continue;
                    }
                    if self.core_within(&p, self.cell_points(q), own2).is_some() {
                        labels[i] = self.cell_cluster[q];
                        break;
                    }
                }
            }
        }
        self.nbr_scratch_cells = around;
        self.labels = labels;
        self.core = core;
    }
}

/// The larger of two gaps and zero, by plain comparisons (the points are finite, so no NaN arrives;
/// only the sign of a zero can differ from `f64::max`, and the gap is squared).
#[inline]
fn positive_gap(a: f64, b: f64) -> f64 {
    let g = if a > b { a } else { b };
    if g > 0.0 { g } else { 0.0 }
}
