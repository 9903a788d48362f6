//! DBSCAN whose eps is a function of range: each point's eps is that of its own range, and two points
//! are neighbours when their distance is at most the **larger** of their two eps.
//!
//! The larger, not the smaller: the neighbour relation must be symmetric for DBSCAN's clusters to be
//! well defined (either rule is), and with the larger a point's neighbourhood only grows with its
//! neighbours' eps, so a surface that straddles two ranges is joined where the sparser side needs it;
//! with the smaller, the nearer point's eps would cap the pair and a surface receding from the sensor
//! would be cut where its points' spacing outgrows the nearer point's eps. Where eps grows slowly with
//! range (a neighbour within eps differs in range by at most eps) the two rules differ by the change
//! of eps over one eps of range, a few per cent.
//!
//! The fast route keeps the grid of [`Dbscan`]: the points are split into **range shells**, each
//! clustered on a grid of its own cell size with per-pair eps checks. A shell holds the points whose
//! range lies in `[a, b)` and, as a halo, every point that can be a neighbour of one of them: range is
//! 1-Lipschitz (the distance from the sensor, or the depth along an axis), and eps does not decrease
//! with range, so a neighbour lies within `[a − eps(b), u)`, `u = b + eps(u)`. The shells are cut so
//! that the largest eps of a shell and its halo is at most 1.15 times the least: the fine grid (side
//! the least eps/√3, which keeps any two points of a cell neighbours) then still needs only its ±2
//! stencil. Core flags come from each shell's run (exact for the shell's own points, whose every
//! neighbour is in the run); a second run per shell, with those core flags given, joins core points,
//! and the shells' clusters are merged by a union-find over the input points (every edge between
//! core points lies within the shell of one of its ends). A cloud whose points all have one eps is
//! clustered by the one-eps route unchanged, and one whose eps spans at most 1.15 in one run.

use super::{Dbscan, DbscanError, NOISE};

/// The largest ratio of eps within one shell and its halo: the fine grid's ±2 stencil covers
/// `2 / √3 ≈ 1.1547` times its least eps.
const SHELL_RATIO: f64 = 1.15;

/// eps as a non-decreasing, piecewise linear function of range, from a table.
///
/// Range is the distance from the sensor origin (a LiDAR's range), or with `depth_axis` the depth
/// along that unit axis (a camera's z); both change by at most the distance between two points,
/// which the range shells rely on. Outside the table eps is its first or last value.
#[derive(Debug, Clone, PartialEq)]
pub struct RangeEps {
    depth_axis: Option<[f64; 3]>,
    first_m: f64,
    step_m: f64,
    eps_m: Vec<f64>,
}

impl RangeEps {
    /// A table of `eps_m[i]` at range `first_m + i · step_m`; `depth_axis` (normalised here) makes
    /// range the depth along it.
    pub fn new(
        depth_axis: Option<[f64; 3]>,
        first_m: f64,
        step_m: f64,
        eps_m: Vec<f64>,
    ) -> Result<Self, DbscanError> {
        let bad = |reason| Err(DbscanError::RangeTable { reason });
        if !(step_m.is_finite() && step_m > 0.0 && first_m.is_finite()) {
            return bad(
                "the first range or the step is not a finite number, or the step is not positive",
            );
        }
        if eps_m.is_empty() || !eps_m.iter().all(|e| e.is_finite() && *e > 0.0) {
            return bad("an eps is not a positive finite number, or the table is empty");
        }
        if eps_m.windows(2).any(|w| w[1] < w[0]) {
            return bad("eps decreases with range");
        }
        let depth_axis = match depth_axis {
            None => None,
            Some(a) => {
                let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                if !(n.is_finite() && n > 0.0) {
                    return bad("the depth axis is not a finite non-zero vector");
                }
                Some(a.map(|v| v / n))
            }
        };
        Ok(Self {
            depth_axis,
            first_m,
            step_m,
            eps_m,
        })
    }

    /// The range of a point, in metres.
    #[inline]
    pub fn range_m(&self, p: &[f32; 3]) -> f64 {
        let q = p.map(f64::from);
        match self.depth_axis {
            None => (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt(),
            Some(a) => q[0] * a[0] + q[1] * a[1] + q[2] * a[2],
        }
    }

    /// eps at `range_m`, linear between the table's entries.
    #[inline]
    pub fn eps_at(&self, range_m: f64) -> f64 {
        let x = (range_m - self.first_m) / self.step_m;
        let last = self.eps_m.len() - 1;
        // Below the table, or a NaN range (which no finite point has).
        if x.is_nan() || x <= 0.0 {
            return self.eps_m[0];
        }
        let i = x.floor() as usize;
        if i >= last {
            return self.eps_m[last];
        }
        let t = x - i as f64;
        self.eps_m[i] + t * (self.eps_m[i + 1] - self.eps_m[i])
    }

    /// The least eps of the table (at its first range).
    pub fn min_eps_m(&self) -> f64 {
        self.eps_m[0]
    }

    /// The table step, in metres.
    pub fn step_m(&self) -> f64 {
        self.step_m
    }

    /// The range shells `(a, b, lo, hi)` of a cloud with ranges `lo_m..=hi_m`: the shell owns
    /// ranges in `[a, b)`, and its run holds the points in `[lo, hi)` (see the module docs).
    fn shells(&self, lo_m: f64, hi_m: f64, out: &mut Vec<[f64; 4]>) {
        out.clear();
        let e_top = self.eps_at(hi_m);
        let halo = |a: f64, b: f64| {
            let below = a - self.eps_at(b);
            // u = b + eps(u), from above: each step stays an upper bound of the fixed point.
            let mut above = b + e_top;
            for _ in 0..3 {
                above = b + self.eps_at(above);
            }
            // Margins against rounding in the ranges (relative 1e-9, far above f64 error).
            (
                below - 1e-9 * (1.0 + below.abs()),
                above + 1e-9 * (1.0 + above.abs()),
            )
        };
        let fits = |a: f64, b: f64| {
            let (lo, hi) = halo(a, b);
            self.eps_at(hi) <= SHELL_RATIO * self.eps_at(lo)
        };
        let mut a = lo_m;
        loop {
            let mut b = a + self.step_m;
            while b <= hi_m && fits(a, b + self.step_m) {
                b += self.step_m;
            }
            if b > hi_m {
                let (lo, _) = halo(a, hi_m);
                out.push([a, f64::INFINITY, lo, f64::INFINITY]);
                return;
            }
            let (lo, hi) = halo(a, b);
            out.push([a, b, lo, hi]);
            a = b;
        }
    }
}

/// The buffers of the range shells, reused from frame to frame.
#[derive(Debug, Default)]
pub(super) struct ShellScratch {
    /// Per input point: its range and eps².
    range: Vec<f64>,
    eps2: Vec<f64>,
    /// `[a, b, lo, hi]` per shell.
    pub(super) bounds: Vec<[f64; 4]>,
    /// The input indices of a shell's run, its points and their eps², and given core flags.
    index: Vec<u32>,
    points: Vec<[f32; 3]>,
    given: Vec<bool>,
    /// Per input point: core flag, union-find parent, and for a border point a core point of its
    /// cluster (`u32::MAX`: none).
    core: Vec<bool>,
    parent: Vec<u32>,
    anchor: Vec<u32>,
    root_label: Vec<i32>,
}

impl ShellScratch {
    pub(super) fn reserved_bytes(&self) -> usize {
        use crate::detect::heap_bytes as bytes;
        bytes(&self.range)
            + bytes(&self.eps2)
            + bytes(&self.bounds)
            + bytes(&self.index)
            + bytes(&self.points)
            + bytes(&self.given)
            + bytes(&self.core)
            + bytes(&self.parent)
            + bytes(&self.anchor)
            + bytes(&self.root_label)
    }
}

impl Dbscan {
    /// [`Dbscan::cluster`] with eps by range (the module docs).
    pub(super) fn cluster_by_range(&mut self, points: &[[f32; 3]]) -> Result<usize, DbscanError> {
        let table = self
            .range_eps
            .take()
            .expect("cluster_by_range is called with a range table");
        let result = self.cluster_shells(points, &table);
        self.range_eps = Some(table);
        result
    }

    fn cluster_shells(
        &mut self,
        points: &[[f32; 3]],
        table: &RangeEps,
    ) -> Result<usize, DbscanError> {
        let mut s = std::mem::take(&mut self.shells);
        s.range.clear();
        s.eps2.clear();
        let (mut lo_m, mut hi_m) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in points {
            let r = table.range_m(p);
            let e = table.eps_at(r);
            lo_m = lo_m.min(r);
            hi_m = hi_m.max(r);
            s.range.push(r);
            s.eps2.push(e * e);
        }
        let (e_lo, e_hi) = (table.eps_at(lo_m), table.eps_at(hi_m));
        let result = if points.is_empty() || e_lo == e_hi {
            // One eps: the one-eps route, exactly.
            self.eps_lo = if points.is_empty() { self.eps_m } else { e_lo };
            self.eps_hi = self.eps_lo;
            self.per_pair = false;
            self.run(points, None, false)
        } else {
            table.shells(lo_m, hi_m, &mut s.bounds);
            self.per_pair = true;
            if s.bounds.len() == 1 {
                self.eps_lo = e_lo;
                self.eps_hi = e_hi;
                std::mem::swap(&mut self.eps2_in, &mut s.eps2);
                let k = self.run(points, None, false);
                std::mem::swap(&mut self.eps2_in, &mut s.eps2);
                k
            } else {
                self.cluster_in_shells(points, &mut s)
            }
        };
        self.shells = s;
        result
    }

    /// Gathers shell `k`'s run (its own points and its halo) into `s.index`, `s.points` and
    /// `self.eps2_in`, and sets the run's eps bounds; false when the shell owns no point.
    fn gather_shell(&mut self, points: &[[f32; 3]], s: &mut ShellScratch, k: usize) -> bool {
        let [a, b, lo, hi] = s.bounds[k];
        s.index.clear();
        s.points.clear();
        self.eps2_in.clear();
        let (mut owned, mut e2_lo, mut e2_hi) = (false, f64::INFINITY, 0.0f64);
        for (i, &r) in s.range.iter().enumerate() {
            if r >= lo && r < hi {
                owned |= r >= a && r < b;
                let e2 = s.eps2[i];
                e2_lo = e2_lo.min(e2);
                e2_hi = e2_hi.max(e2);
                s.index.push(i as u32);
                s.points.push(points[i]);
                self.eps2_in.push(e2);
            }
        }
        self.eps_lo = e2_lo.sqrt();
        self.eps_hi = e2_hi.sqrt();
        owned
    }

    fn cluster_in_shells(
        &mut self,
        points: &[[f32; 3]],
        s: &mut ShellScratch,
    ) -> Result<usize, DbscanError> {
        let n = points.len();
        s.core.clear();
        s.core.resize(n, false);
        // Core flags: exact for each shell's own points.
        for k in 0..s.bounds.len() {
            if !self.gather_shell(points, s, k) {
                continue;
            }
            let sub = std::mem::take(&mut s.points);
            let run = self.run(&sub, None, true);
            s.points = sub;
            run?;
            let [a, b, _, _] = s.bounds[k];
            for (j, &i) in s.index.iter().enumerate() {
                let r = s.range[i as usize];
                if r >= a && r < b {
                    s.core[i as usize] = self.core[j];
                }
            }
        }
        // Clusters: each shell joins its core points with every core flag known.
        s.parent.clear();
        s.parent.extend(0..n as u32);
        s.anchor.clear();
        s.anchor.resize(n, u32::MAX);
        for k in 0..s.bounds.len() {
            if !self.gather_shell(points, s, k) {
                continue;
            }
            s.given.clear();
            s.given.extend(s.index.iter().map(|&i| s.core[i as usize]));
            let (sub, given) = (std::mem::take(&mut s.points), std::mem::take(&mut s.given));
            let run = self.run(&sub, Some(&given), false);
            (s.points, s.given) = (sub, given);
            let clusters = run?;
            let [a, b, _, _] = s.bounds[k];
            for c in 0..clusters {
                let members = self.members(c);
                let Some(&first) = members.iter().find(|&&j| s.given[j as usize]) else {
                    continue;
                };
                let first = s.index[first as usize];
                for &j in members {
                    let i = s.index[j as usize];
                    if s.given[j as usize] {
                        let (x, y) = (
                            Self::find_root(&mut s.parent, first),
                            Self::find_root(&mut s.parent, i),
                        );
                        if x != y {
                            s.parent[x.max(y) as usize] = x.min(y);
                        }
                    } else {
                        let r = s.range[i as usize];
                        if r >= a && r < b {
                            s.anchor[i as usize] = first;
                        }
                    }
                }
            }
        }
        // Labels: clusters numbered by their first core point in input order.
        s.root_label.clear();
        s.root_label.resize(n, NOISE);
        self.labels.clear();
        self.labels.resize(n, NOISE);
        let mut clusters = 0i32;
        for i in 0..n {
            if s.core[i] {
                let root = Self::find_root(&mut s.parent, i as u32) as usize;
                if s.root_label[root] == NOISE {
                    s.root_label[root] = clusters;
                    clusters += 1;
                }
                self.labels[i] = s.root_label[root];
            }
        }
        for i in 0..n {
            if !s.core[i] && s.anchor[i] != u32::MAX {
                let root = Self::find_root(&mut s.parent, s.anchor[i]) as usize;
                self.labels[i] = s.root_label[root];
            }
        }
        self.core.clear();
        self.core.extend_from_slice(&s.core);
        self.clusters = clusters as usize;
        self.build_members();
        Ok(self.clusters)
    }
}
