//! Global nearest-neighbour assignment of tracks to candidates: the Hungarian (Kuhn–Munkres) method
//! on the gated cost matrix, with "no candidate" as an option for every track.
//!
//! Takes a `tracks × candidates` matrix of costs, `None` where the gate forbids the pair, and the
//! cost of leaving a track unassigned; gives for every track its candidate or none, minimising the
//! total cost. Every track gets a private "miss" column at `miss_cost`, so the square problem is
//! `tracks × (candidates + tracks)` and a pair dearer than a miss is never chosen. The solver is the
//! O(n²·m) shortest-augmenting-path form with row and column potentials (Kuhn 1955, Munkres 1957;
//! Jonker–Volgenant's formulation); its buffers are kept, so a frame allocates nothing once warm.
//!
//! Why not the `pathfinding` crate's `kuhn_munkres`: it needs `Ord` integer weights (so the
//! Mahalanobis costs would be quantised) and maximises; forbidden pairs and misses would still need
//! this padding.

/// A cost standing for "forbidden" inside the solver: larger than any sum of allowed costs.
const FORBIDDEN: f64 = 1e12;

/// The assignment solver and its reusable buffers.
#[derive(Debug, Clone, Default)]
pub struct Assigner {
    /// Row-major `rows × cols` padded matrix.
    cost: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
    /// `col_row[j]`: the row (1-based, 0 = none) assigned to column j (1-based).
    col_row: Vec<usize>,
    way: Vec<usize>,
    min_v: Vec<f64>,
    used: Vec<bool>,
}

impl Assigner {
    /// Assigns each of `tracks` rows a candidate column of `costs` (row-major, `tracks ×
    /// candidates`, `None` = gated out) or none; writes the choice per track into `out` (cleared
    /// first). A track is left unassigned when every allowed pair costs more than `miss_cost`.
    pub fn assign(
        &mut self,
        costs: &[Option<f64>],
        tracks: usize,
        candidates: usize,
        miss_cost: f64,
        out: &mut Vec<Option<usize>>,
    ) {
        debug_assert_eq!(costs.len(), tracks * candidates);
        out.clear();
        if tracks == 0 {
            return;
        }
        let cols = candidates + tracks;
        self.cost.clear();
        for i in 0..tracks {
            for j in 0..candidates {
                let c = costs[i * candidates + j].filter(|c| c.is_finite());
                self.cost.push(c.map_or(FORBIDDEN, |c| c.max(0.0)));
            }
            for k in 0..tracks {
                self.cost.push(if k == i { miss_cost } else { FORBIDDEN });
            }
        }
        self.solve(tracks, cols);
        out.resize(tracks, None);
        for j in 1..=candidates {
            let row = self.col_row[j];
            if row > 0 && self.cost[(row - 1) * cols + (j - 1)] < FORBIDDEN {
                out[row - 1] = Some(j - 1);
            }
        }
    }

    /// The minimum-cost assignment of every row of the padded `rows × cols` matrix (rows ≤ cols),
    /// left in `col_row`.
    fn solve(&mut self, rows: usize, cols: usize) {
        let at = |cost: &[f64], i: usize, j: usize| cost[(i - 1) * cols + (j - 1)];
        for buf in [&mut self.u, &mut self.v, &mut self.min_v] {
            buf.clear();
        }
        self.u.resize(rows + 1, 0.0);
        self.v.resize(cols + 1, 0.0);
        self.col_row.clear();
        self.col_row.resize(cols + 1, 0);
        self.way.clear();
        self.way.resize(cols + 1, 0);
        for i in 1..=rows {
            self.col_row[0] = i;
            let mut j0 = 0;
            self.min_v.clear();
            self.min_v.resize(cols + 1, f64::INFINITY);
            self.used.clear();
            self.used.resize(cols + 1, false);
            loop {
                self.used[j0] = true;
                let i0 = self.col_row[j0];
                let (mut delta, mut j1) = (f64::INFINITY, 0);
                for j in 1..=cols {
                    if self.used[j] {
                        continue;
                    }
                    let reduced = at(&self.cost, i0, j) - self.u[i0] - self.v[j];
                    if reduced < self.min_v[j] {
                        self.min_v[j] = reduced;
                        self.way[j] = j0;
                    }
                    if self.min_v[j] < delta {
                        delta = self.min_v[j];
                        j1 = j;
                    }
                }
                for j in 0..=cols {
                    if self.used[j] {
                        self.u[self.col_row[j]] += delta;
                        self.v[j] -= delta;
                    } else {
                        self.min_v[j] -= delta;
                    }
                }
                j0 = j1;
                if self.col_row[j0] == 0 {
                    break;
                }
            }
            // Augment along the alternating path back to the root.
            loop {
                let j1 = self.way[j0];
                self.col_row[j0] = self.col_row[j1];
                j0 = j1;
                if j0 == 0 {
                    break;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// The least total over every partial assignment (brute force).
    fn brute_force(costs: &[Option<f64>], tracks: usize, candidates: usize, miss: f64) -> f64 {
        fn go(
            i: usize,
            taken: &mut Vec<bool>,
            costs: &[Option<f64>],
            tracks: usize,
            candidates: usize,
            miss: f64,
        ) -> f64 {
            if i == tracks {
                return 0.0;
            }
            let mut best = miss + go(i + 1, taken, costs, tracks, candidates, miss);
            for j in 0..candidates {
                if let Some(c) = costs[i * candidates + j]
                    && !taken[j]
                {
                    taken[j] = true;
                    best = best.min(c + go(i + 1, taken, costs, tracks, candidates, miss));
                    taken[j] = false;
                }
            }
            best
        }
        go(
            0,
            &mut vec![false; candidates],
            costs,
            tracks,
            candidates,
            miss,
        )
    }

    fn total(costs: &[Option<f64>], candidates: usize, miss: f64, out: &[Option<usize>]) -> f64 {
        out.iter()
            .enumerate()
            .map(|(i, j)| j.map_or(miss, |j| costs[i * candidates + j].unwrap()))
            .sum()
    }

    #[test]
    fn no_tracks_or_no_candidates() {
        let mut a = Assigner::default();
        let mut out = vec![Some(3)];
        a.assign(&[], 0, 4, 1.0, &mut out);
        assert!(out.is_empty());
        a.assign(&[], 3, 0, 1.0, &mut out);
        assert_eq!(out, [None, None, None]);
    }

    #[test]
    fn a_pair_dearer_than_a_miss_is_left_out() {
        let mut a = Assigner::default();
        let mut out = Vec::new();
        a.assign(&[Some(5.0), None], 1, 2, 1.0, &mut out);
        assert_eq!(out, [None]);
        a.assign(&[Some(0.5), None], 1, 2, 1.0, &mut out);
        assert_eq!(out, [Some(0)]);
    }

    #[test]
    fn global_not_greedy() {
        // Greedy takes (0, 0) at 1 and leaves track 1 with 10; the optimum is 2 + 2.
        let costs = [Some(1.0), Some(2.0), Some(2.0), Some(10.0)];
        let mut out = Vec::new();
        Assigner::default().assign(&costs, 2, 2, 20.0, &mut out);
        assert_eq!(out, [Some(1), Some(0)]);
    }

    #[test]
    fn matches_brute_force_on_random_gated_matrices() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut a = Assigner::default();
        let mut out = Vec::new();
        for _ in 0..2000 {
            let tracks = rng.random_range(0..6);
            let candidates = rng.random_range(0..7);
            let miss = rng.random_range(0.5..10.0);
            let costs: Vec<Option<f64>> = (0..tracks * candidates)
                .map(|_| rng.random_bool(0.6).then(|| rng.random_range(0.0..12.0)))
                .collect();
            a.assign(&costs, tracks, candidates, miss, &mut out);
            assert_eq!(out.len(), tracks);
            let mut seen = vec![false; candidates];
            for j in out.iter().flatten() {
                assert!(!seen[*j], "candidate {j} assigned twice");
                seen[*j] = true;
            }
            let got = total(&costs, candidates, miss, &out);
            let best = brute_force(&costs, tracks, candidates, miss);
            assert!((got - best).abs() < 1e-9, "{got} vs {best}: {costs:?}");
        }
    }
}
