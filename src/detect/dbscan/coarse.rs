//! The coarse grid's work (cells of side eps, 27-cell neighbourhoods): core points by vectorised
//! counts, and for sparse clouds a point-level union-find and labels.

use super::{Dbscan, NOISE};

impl Dbscan {
    /// The per-point core flags, all false and sized for this grid, taken out of `self` (the caller
    /// puts them back); the per-cell `has_core` flags cleared likewise. Both buffers are reused.
    pub(super) fn take_cleared_core_flags(&mut self) -> Vec<bool> {
        let mut core = std::mem::take(&mut self.sorted_core);
        core.clear();
        core.resize(self.sorted.len(), false);
        self.has_core.clear();
        self.has_core.resize(self.keys.len(), false);
        core
    }

    /// Core flags given per input point (`given`), for this grid's cells.
    pub(super) fn set_core_points(&mut self, given: &[bool]) {
        let mut core = self.take_cleared_core_flags();
        for r in 0..self.keys.len() {
            for pos in self.cell_points(r) {
                if given[self.sorted_index[pos] as usize] {
                    core[pos] = true;
                    self.has_core[r] = true;
                }
            }
        }
        self.sorted_core = core;
    }

    /// Core flags on the coarse grid: every point counts its neighbours point by point in its own and
    /// the 26 surrounding cells, stopping at min_points.
    pub(super) fn find_core_points_sparse(&mut self) {
        let eps2 = self.eps_lo * self.eps_lo;
        let min_points = self.min_points;
        let mut core = self.take_cleared_core_flags();
        for r in 0..self.keys.len() {
            let reachable: usize = self.cell_points(r).len()
                + self
                    .neighbour_runs(r)
                    .iter()
                    .map(|&w| self.run_points(w).len())
                    .sum::<usize>();
            if reachable < min_points {
                continue;
            }
            for j in self.cell_points(r) {
                let p = self.point(j);
                let own2 = self.eps2_of(j, eps2);
                let mut count = self.count_near(&p, self.cell_points(r), own2);
                // A run's points are consecutive: one vectorised count per run of cells.
                for &w in self.neighbour_runs(r) {
                    if count >= min_points {
                        break;
                    }
                    count += self.count_near(&p, self.run_points(w), own2);
                }
                if count >= min_points {
                    core[j] = true;
                    self.has_core[r] = true;
                }
            }
        }
        self.sorted_core = core;
    }

    /// Clusters on the coarse grid: a point-level union-find over core pairs within eps, then border
    /// points join a core point within eps.
    pub(super) fn cluster_points_sparse(&mut self) {
        let eps2 = self.eps_lo * self.eps_lo;
        let n = self.sorted.len();
        let mut parent = std::mem::take(&mut self.point_parent);
        parent.clear();
        parent.extend(0..n as u32);
        for r in 0..self.keys.len() {
            if !self.has_core[r] {
                continue;
            }
            for j in self.cell_points(r) {
                if !self.sorted_core[j] {
                    continue;
                }
                let p = self.point(j);
                let own2 = self.eps2_of(j, eps2);
                // Pairs inside the cell once (s > j), and each neighbour cell pair once (q > r).
                let later = (j + 1)..self.start[r + 1] as usize;
                let others = self
                    .neighbours(r)
                    .filter(|&q| q > r && self.has_core[q])
                    .flat_map(|q| self.cell_points(q));
                for s in later.chain(others) {
                    let (dx, dy, dz) = (self.sx[s] - p[0], self.sy[s] - p[1], self.sz[s] - p[2]);
                    if self.sorted_core[s] && self.is_near(s, dx * dx + dy * dy + dz * dz, own2) {
                        let (a, b) = (
                            Self::find_root(&mut parent, j as u32),
                            Self::find_root(&mut parent, s as u32),
                        );
                        if a != b {
                            parent[a.max(b) as usize] = a.min(b);
                        }
                    }
                }
            }
        }
        // Cluster indices by first core point in sorted order; border points take a core neighbour's.
        let mut root_cluster = std::mem::take(&mut self.cell_cluster);
        root_cluster.clear();
        root_cluster.resize(n, NOISE);
        let mut clusters = 0i32;
        let mut labels = std::mem::take(&mut self.labels);
        labels.clear();
        labels.resize(n, NOISE);
        let mut core = std::mem::take(&mut self.core);
        core.clear();
        core.resize(n, false);
        for j in 0..n {
            if self.sorted_core[j] {
                let root = Self::find_root(&mut parent, j as u32) as usize;
                if root_cluster[root] == NOISE {
                    root_cluster[root] = clusters;
                    clusters += 1;
                }
                let i = self.sorted_index[j] as usize;
                labels[i] = root_cluster[root];
                core[i] = true;
            }
        }
        for r in 0..self.keys.len() {
            for j in self.cell_points(r) {
                if self.sorted_core[j] {
                    continue;
                }
                let p = self.point(j);
                let own2 = self.eps2_of(j, eps2);
                let cells = std::iter::once(r).chain(self.neighbours(r));
                for q in cells {
                    if !self.has_core[q] {
                        continue;
                    }
                    if let Some(s) = self.core_within(&p, self.cell_points(q), own2) {
                        let root = Self::find_root(&mut parent, s as u32) as usize;
                        labels[self.sorted_index[j] as usize] = root_cluster[root];
                        break;
                    }
                }
            }
        }
        self.point_parent = parent;
        self.cell_cluster = root_cluster;
        self.labels = labels;
        self.core = core;
        self.clusters = clusters as usize;
    }
}
