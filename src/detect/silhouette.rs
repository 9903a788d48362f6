//! Free-space evidence: how solid a cluster is as the sensor sees it.
//!
//! A robot is a solid body: every ray that meets its outline, as seen from the sensor, ends on it.
//! A chair's seat on its legs or a table's top on its legs are not: between the legs the rays pass
//! through and end on the floor or a wall behind. The box of such a cluster can be as large as a
//! partly hidden robot's, so its features cannot tell the two apart; the rays around it can.
//!
//! [`Silhouette::fill`] projects the cluster's points onto a grid of directions around its centre
//! (the gnomonic projection `(p·e₁, p·e₂) / (p·d)`, `d` the direction of the cluster's centroid,
//! `e₁` horizontal, `e₂` towards up; cells `cell_rad` wide) and takes its **outline**: the
//! rectangle of cells it spans, across and up (a robot stands upright, and how much of its
//! rectangle its own silhouette fills is measured on its views). Every other return of the frame
//! whose direction falls into an outline cell the cluster does not occupy is then classed by its
//! depth along `d`:
//! - farther than the cluster's far side (plus a margin): the ray passed through the outline — a
//!   **see-through** cell;
//! - nearer than the cluster's near side (minus the margin): something in front hides that part —
//!   the cell says nothing, as does a cell no ray returned from (out of the field of view, a
//!   dropout).
//!
//! The fill is `occupied / (occupied + see-through)`: near 1 for a solid box seen whole or partly
//! hidden, lower for a cluster with holes or an outline far from its rectangle (a leg with a strip
//! of seat). The detector compares it with the fill of the robot's own views,
//! rendered the same way (`super::views`), where a ray that misses the robot is see-through.
//!
//! A frame holds hundreds of thousands of returns and an outline sees a few thousand of them:
//! [`Silhouette::fill_frame`] puts the frame's returns into blocks of consecutive returns with their
//! boxes once per frame (consecutive returns of a scan or a depth image lie close together) and
//! classes only the returns of blocks whose box can reach the outline's cone. A cell's final state
//! does not depend on which returns are looked at in which order, as long as none that reaches the
//! outline is left out, so the fill is that of the full scan ([`Silhouette::fill`]).

use nalgebra::Vector3;

/// A cluster's outline larger than this many cells a side is not measured (a wall, not a robot):
/// the grid stays small.
const MAX_CELLS_PER_SIDE: i64 = 400;

/// The outline cells of a cluster and what the frame's other returns say about them.
#[derive(Debug, Clone, Default)]
pub struct Silhouette {
    /// Per cell of the cluster's outline: occupied, open (not occupied, no evidence yet),
    /// see-through, or hidden by a nearer return.
    cells: Vec<u8>,
    /// The cell of each point of the cluster.
    cluster_cells: Vec<[i64; 2]>,
    /// The frame's returns in blocks, for [`Silhouette::fill_frame`].
    blocks: FrameBlocks,
}

const OCCUPIED: u8 = 1;
const OPEN: u8 = 2;
const SEE_THROUGH: u8 = 3;
const HIDDEN: u8 = 4;

/// The outcome of [`Silhouette::fill`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fill {
    /// Outline cells holding a point of the cluster.
    pub occupied: usize,
    /// Outline cells a ray passed through.
    pub see_through: usize,
    /// The outline's size in cells, across and up.
    pub size: [usize; 2],
}

impl Fill {
    /// `occupied / (occupied + see_through)`; `None` without occupied cells.
    pub fn ratio(&self) -> Option<f64> {
        (self.occupied > 0)
            .then(|| self.occupied as f64 / (self.occupied + self.see_through) as f64)
    }

    /// How far the ratio of the same body can move with the grid's phase: shifting the grid by a
    /// cell can gain or lose one row and one column of the outline, `1/width + 1/height`.
    pub fn phase_tolerance(&self) -> f64 {
        1.0 / self.size[0].max(1) as f64 + 1.0 / self.size[1].max(1) as f64
    }
}

/// The projection of one cluster: its basis and grid.
struct Frame {
    d: Vector3<f64>,
    e1: Vector3<f64>,
    e2: Vector3<f64>,
    cell: f64,
}

impl Frame {
    /// Depth along `d` and grid cell of `p`; `None` behind the eye.
    fn project(&self, p: &[f32; 3]) -> Option<(f64, i64, i64)> {
        let p = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        let w = p.dot(&self.d);
        if w <= 1e-6 {
            return None;
        }
        let u = p.dot(&self.e1) / w;
        let v = p.dot(&self.e2) / w;
        Some((w, floor_i64(u / self.cell), floor_i64(v / self.cell)))
    }
}

/// `x.floor() as i64` for every `x` (NaN gives 0, out-of-range values saturate), without the
/// library call `floor` is on targets without SSE4.1.
#[inline]
fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    // `t` is `x` rounded towards zero: one above the floor for a negative non-integer `x`.
    t.saturating_sub(i64::from((t as f64) > x))
}

/// The outline of one cluster: its grid and the cell states, before the frame's returns are
/// classed into it.
struct Outline {
    frame: Frame,
    u_lo: i64,
    v_lo: i64,
    width: i64,
    height: i64,
    near: f64,
    far: f64,
    margin_m: f64,
}

impl Outline {
    /// The outline's cone in the frame, widened by [`PREFILTER_SLACK`]: `bounds` for
    /// [`Outline::class`]'s test without division.
    fn prefilter(&self) -> Prefilter {
        let f32v = |v: &Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
        let (u_hi, v_hi) = (self.u_lo + self.width, self.v_lo + self.height);
        Prefilter {
            d: f32v(&self.frame.d),
            e1: f32v(&self.frame.e1),
            e2: f32v(&self.frame.e2),
            bounds: [self.u_lo, u_hi, self.v_lo, v_hi].map(|k| (k as f64 * self.frame.cell) as f32),
        }
    }

    /// Classes one return `q` of the frame into `cells`: a cell some ray passed through while
    /// another return in it lies in front of the cluster says nothing (the hiding return wins).
    /// The final state of a cell does not depend on the order the returns come in.
    #[inline]
    fn class(&self, pre: &Prefilter, cells: &mut [u8], q: &[f32; 3]) {
        // Most returns of a frame lie outside the outline's directions: they are left out by
        // comparing p·e₁ and p·e₂ with the outline's bounds scaled by p·d (in f32, no division),
        // and only those inside are projected exactly.
        let dot = |a: &[f32; 3], b: &[f32; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let w = dot(q, &pre.d);
        if w <= 1e-6 {
            return;
        }
        let bounds = &pre.bounds;
        let (a, b) = (dot(q, &pre.e1), dot(q, &pre.e2));
        let (lo_u, hi_u) = (bounds[0] * w, bounds[1] * w);
        let (lo_v, hi_v) = (bounds[2] * w, bounds[3] * w);
        let pad = |x: f32| x.abs() * PREFILTER_SLACK + 1e-6;
        if a < lo_u - pad(lo_u)
            || a > hi_u + pad(hi_u)
            || b < lo_v - pad(lo_v)
            || b > hi_v + pad(hi_v)
        {
            return;
        }
        let Some((w, u, v)) = self.frame.project(q) else {
            return;
        };
        if u < self.u_lo
            || u >= self.u_lo + self.width
            || v < self.v_lo
            || v >= self.v_lo + self.height
        {
            return;
        }
        let cell = &mut cells[((u - self.u_lo) * self.height + (v - self.v_lo)) as usize];
        if (*cell == OPEN || *cell == SEE_THROUGH) && w < self.near - self.margin_m {
            *cell = HIDDEN;
        } else if *cell == OPEN && w > self.far + self.margin_m {
            *cell = SEE_THROUGH;
        }
    }

    /// Whether a block of returns within `bounds` may hold a return [`Outline::class`]'s
    /// prefilter lets through: false only when the box lies wholly outside one of the half-spaces
    /// of the outline's cone (behind the eye, or beyond one of its four sides) by more than the
    /// prefilter's slack and rounding.
    fn may_reach(&self, cone: &Cone, bounds: &BlockBounds) -> bool {
        if !bounds.r.is_finite() {
            return true;
        }
        let (lo, hi) = (bounds.lo.map(f64::from), bounds.hi.map(f64::from));
        let tol = CONE_TOLERANCE * cone.norm * f64::from(bounds.r) + 1e-5;
        cone.normals.iter().all(|n| {
            let reach: f64 = (0..3).map(|i| (n[i] * lo[i]).max(n[i] * hi[i])).sum();
            reach >= -tol
        })
    }

    /// The half-spaces through the eye whose intersection holds every direction of the outline:
    /// `d`, `e₁ − u₀ d`, `u₁ d − e₁`, `e₂ − v₀ d`, `v₁ d − e₂` (u₀, u₁, v₀, v₁ the outline's
    /// bounds).
    fn cone(&self) -> Cone {
        let Frame { d, e1, e2, cell } = &self.frame;
        let u0 = self.u_lo as f64 * cell;
        let u1 = (self.u_lo + self.width) as f64 * cell;
        let v0 = self.v_lo as f64 * cell;
        let v1 = (self.v_lo + self.height) as f64 * cell;
        let normals =
            [*d, e1 - d * u0, d * u1 - e1, e2 - d * v0, d * v1 - e2].map(|n| [n.x, n.y, n.z]);
        let norm = normals
            .iter()
            .map(|n| n.iter().map(|c| c.abs()).sum::<f64>())
            .fold(0.0, f64::max);
        Cone { normals, norm }
    }
}

/// The f32 basis and bounds of [`Outline::class`]'s prefilter.
struct Prefilter {
    d: [f32; 3],
    e1: [f32; 3],
    e2: [f32; 3],
    bounds: [f32; 4],
}

/// The relative widening of the prefilter's bounds (about 1e-4): it must never leave out a return
/// the exact projection puts into the outline.
const PREFILTER_SLACK: f32 = 1.0 + 1e-4 - 1.0;

/// The half-spaces of an outline's cone ([`Outline::cone`]) and the largest 1-norm of their
/// normals.
struct Cone {
    normals: [[f64; 3]; 5],
    norm: f64,
}

/// [`Outline::may_reach`]'s margin per unit of `|n|₁ · max |coordinate|`: the prefilter's slack
/// (1e-4) and the f32 rounding of its dot products (a few 1e-7) are well inside it, so a block it
/// rejects holds no return the prefilter would have let through.
const CONE_TOLERANCE: f64 = 1e-3;

/// Consecutive returns per block of [`FrameBlocks`].
const BLOCK_LEN: usize = 64;

/// The axis-aligned box of one block of returns.
#[derive(Debug, Clone, Copy)]
struct BlockBounds {
    lo: [f32; 3],
    hi: [f32; 3],
    /// The largest |coordinate| of the box; not finite when a return has an infinite coordinate or
    /// a coordinate is NaN in every return (such a block is always scanned).
    r: f32,
}

/// The returns of one frame in blocks of [`BLOCK_LEN`] consecutive returns, each with its box:
/// consecutive returns of a scan or a depth image lie close together, so most blocks lie wholly
/// outside a cluster's outline and are skipped without looking at their returns.
#[derive(Debug, Clone, Default)]
struct FrameBlocks {
    bounds: Vec<BlockBounds>,
    /// The address and length of the frame `bounds` were built for; `None` after
    /// [`Silhouette::new_frame`].
    frame: Option<(usize, usize)>,
}

impl FrameBlocks {
    /// Builds the blocks of `frame` unless they were built for it since the last reset.
    fn index(&mut self, frame: &[[f32; 3]]) {
        let key = (frame.as_ptr() as usize, frame.len());
        if self.frame == Some(key) {
            return;
        }
        self.bounds.clear();
        self.bounds
            .extend(frame.chunks(BLOCK_LEN).map(block_bounds));
        self.frame = Some(key);
    }
}

/// The box of `points` (NaN coordinates left out: such a return is never classed).
fn block_bounds(points: &[[f32; 3]]) -> BlockBounds {
    // Twelve lanes, four returns at a time, so that the loop runs on vector registers; lane k
    // holds coordinate k % 3. `x < lo` is false for NaN, which is thereby left out.
    let (mut lo, mut hi) = ([f32::INFINITY; 12], [f32::NEG_INFINITY; 12]);
    let mut groups = points.as_flattened().chunks_exact(12);
    for g in &mut groups {
        for k in 0..12 {
            lo[k] = if g[k] < lo[k] { g[k] } else { lo[k] };
            hi[k] = if g[k] > hi[k] { g[k] } else { hi[k] };
        }
    }
    for (k, &x) in groups.remainder().iter().enumerate() {
        lo[k] = if x < lo[k] { x } else { lo[k] };
        hi[k] = if x > hi[k] { x } else { hi[k] };
    }
    let (mut blo, mut bhi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for k in 0..12 {
        blo[k % 3] = blo[k % 3].min(lo[k]);
        bhi[k % 3] = bhi[k % 3].max(hi[k]);
    }
    // An empty range (every value NaN) leaves lo = +∞: not finite, so the block is always scanned.
    let r = (0..3).fold(0.0f32, |r, i| {
        greater(r, greater(blo[i].abs(), bhi[i].abs()))
    });
    BlockBounds {
        lo: blo,
        hi: bhi,
        r,
    }
}

/// `a` when it is above `b`, else `b` (so `b` when `a` is NaN).
#[inline]
fn greater(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

impl Silhouette {
    /// The fill of `cluster`'s outline, seen from the origin with `up` the floor's normal (both in
    /// the same frame), against the returns `others` (any points of the frame; the cluster's own
    /// among them are ignored); cells `cell_rad` wide, depth margin `margin_m`. `None` when the
    /// cluster is empty, has a point behind the eye, lies straight above or below it, or spans more
    /// than [`MAX_CELLS_PER_SIDE`] cells.
    ///
    /// Looks at every return; [`Silhouette::fill_frame`] gives the same fill for many clusters of
    /// one frame, looking only at the returns near each outline.
    pub fn fill<'a>(
        &mut self,
        cluster: &[[f32; 3]],
        others: impl IntoIterator<Item = &'a [f32; 3]>,
        up: &Vector3<f64>,
        cell_rad: f64,
        margin_m: f64,
    ) -> Option<Fill> {
        let outline = self.outline(cluster, up, cell_rad, margin_m)?;
        let pre = outline.prefilter();
        for q in others {
            outline.class(&pre, &mut self.cells, q);
        }
        Some(self.count(&outline))
    }

    /// Forgets the frame [`Silhouette::fill_frame`] indexed: call it before the first fill of each
    /// new frame.
    pub fn new_frame(&mut self) {
        self.blocks.frame = None;
    }

    /// The same as [`Silhouette::fill`] against all of `frame`, but the frame's returns are put
    /// into blocks of consecutive returns with their boxes on the first call after
    /// [`Silhouette::new_frame`], and each call then looks only at the blocks whose box can reach
    /// its outline. Every call between two `new_frame`s must pass the same, unchanged `frame`.
    pub fn fill_frame(
        &mut self,
        cluster: &[[f32; 3]],
        frame: &[[f32; 3]],
        up: &Vector3<f64>,
        cell_rad: f64,
        margin_m: f64,
    ) -> Option<Fill> {
        let outline = self.outline(cluster, up, cell_rad, margin_m)?;
        self.blocks.index(frame);
        let (pre, cone) = (outline.prefilter(), outline.cone());
        for (bounds, block) in self.blocks.bounds.iter().zip(frame.chunks(BLOCK_LEN)) {
            if outline.may_reach(&cone, bounds) {
                for q in block {
                    outline.class(&pre, &mut self.cells, q);
                }
            }
        }
        Some(self.count(&outline))
    }

    /// The outline of `cluster` (see [`Silhouette::fill`]), with `cells` set to its occupied and
    /// open cells.
    fn outline(
        &mut self,
        cluster: &[[f32; 3]],
        up: &Vector3<f64>,
        cell_rad: f64,
        margin_m: f64,
    ) -> Option<Outline> {
        let sum = cluster.iter().fold(Vector3::zeros(), |s, p| {
            s + Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)
        });
        let d = sum.try_normalize(1e-9)?;
        let e1 = up.cross(&d).try_normalize(1e-9)?;
        let frame = Frame {
            d,
            e1,
            e2: d.cross(&e1),
            cell: cell_rad,
        };
        // The cluster's cells and depth span.
        let (mut u_lo, mut u_hi, mut v_lo, mut v_hi) = (i64::MAX, i64::MIN, i64::MAX, i64::MIN);
        let (mut near, mut far) = (f64::INFINITY, f64::NEG_INFINITY);
        self.cluster_cells.clear();
        for p in cluster {
            let (w, u, v) = frame.project(p)?;
            (u_lo, u_hi, v_lo, v_hi) = (u_lo.min(u), u_hi.max(u), v_lo.min(v), v_hi.max(v));
            (near, far) = (near.min(w), far.max(w));
            self.cluster_cells.push([u, v]);
        }
        let (width, height) = (u_hi - u_lo + 1, v_hi - v_lo + 1);
        if width > MAX_CELLS_PER_SIDE || height > MAX_CELLS_PER_SIDE {
            return None;
        }
        self.cells.clear();
        self.cells.resize((width * height) as usize, OPEN);
        for &[u, v] in &self.cluster_cells {
            self.cells[((u - u_lo) * height + (v - v_lo)) as usize] = OCCUPIED;
        }
        Some(Outline {
            frame,
            u_lo,
            v_lo,
            width,
            height,
            near,
            far,
            margin_m,
        })
    }

    /// The fill of `outline` from the cell states.
    fn count(&self, outline: &Outline) -> Fill {
        let occupied = self.cells.iter().filter(|&&c| c == OCCUPIED).count();
        let see_through = self.cells.iter().filter(|&&c| c == SEE_THROUGH).count();
        Fill {
            occupied,
            see_through,
            size: [outline.width as usize, outline.height as usize],
        }
    }

    /// The bytes reserved by the grid (at most [`MAX_CELLS_PER_SIDE`]² cells), the cluster's cells
    /// and the frame's blocks.
    pub fn reserved_bytes(&self) -> usize {
        self.cells.capacity()
            + self.cluster_cells.capacity() * std::mem::size_of::<[i64; 2]>()
            + self.blocks.bounds.capacity() * std::mem::size_of::<BlockBounds>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::seq::SliceRandom;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Points on a grid `step` apart of the vertical rectangle x = `depth`, |y| ≤ `half_w`,
    /// `z_lo` ≤ z ≤ `z_hi`, seen from the origin looking along +x.
    fn wall(depth: f32, half_w: f32, z_lo: f32, z_hi: f32, step: f32) -> Vec<[f32; 3]> {
        let mut out = Vec::new();
        let (ny, nz) = (
            (2.0 * half_w / step).round() as i32,
            ((z_hi - z_lo) / step).round() as i32,
        );
        for i in 0..=ny {
            for j in 0..=nz {
                out.push([depth, -half_w + i as f32 * step, z_lo + j as f32 * step]);
            }
        }
        out
    }

    /// A wall `depth` m away, 3 m × 3 m, sampled every `step` m: what rays around a cluster end on.
    fn background(depth: f32, step: f32) -> Vec<[f32; 3]> {
        wall(depth, 1.5, -1.5, 1.5, step)
    }

    const CELL: f64 = 0.02; // rad: 2 cm at 1 m
    const UP: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);

    #[test]
    fn a_solid_body_is_full_and_a_seat_on_legs_is_not() {
        let body = wall(1.0, 0.2, -0.2, 0.2, 0.01);
        let behind = background(3.0, 0.03);
        let mut s = Silhouette::default();
        let solid = s.fill(&body, &behind, &UP, CELL, 0.05).unwrap();
        assert_eq!(solid.see_through, 0, "{solid:?}");
        assert_eq!(solid.ratio(), Some(1.0));
        // A seat (the top 4 cm) on two legs: the rays between the legs reach the wall behind.
        let seat: Vec<[f32; 3]> = body
            .iter()
            .copied()
            .filter(|p| p[2] >= 0.16 || p[1].abs() >= 0.17)
            .collect();
        let f = s.fill(&seat, &behind, &UP, CELL, 0.05).unwrap();
        assert!(f.ratio().unwrap() < 0.4, "{f:?}");
    }

    #[test]
    fn what_is_hidden_or_out_of_sight_says_nothing() {
        let body = wall(1.0, 0.2, -0.2, 0.2, 0.01);
        let seat: Vec<[f32; 3]> = body
            .iter()
            .copied()
            .filter(|p| p[2] >= 0.16 || p[1].abs() >= 0.17)
            .collect();
        let mut s = Silhouette::default();
        // No return behind the gap (out of the field of view, or no return at all).
        let none = s.fill(&seat, &[], &UP, CELL, 0.05).unwrap();
        assert_eq!(none.ratio(), Some(1.0));
        // A box in front hides the gap: whatever lies behind, the cell says nothing.
        let mut frame = background(3.0, 0.01);
        frame.extend(wall(0.5, 0.1, -0.1, 0.05, 0.005));
        let hidden = s.fill(&seat, &frame, &UP, CELL, 0.05).unwrap();
        let open = s
            .fill(&seat, &background(3.0, 0.01), &UP, CELL, 0.05)
            .unwrap();
        assert!(
            hidden.see_through < open.see_through / 2,
            "{hidden:?} {open:?}"
        );
        // Returns within the margin behind the cluster are its own surface's depth, not a hole.
        let near_behind = s
            .fill(&seat, &background(1.03, 0.01), &UP, CELL, 0.05)
            .unwrap();
        assert_eq!(near_behind.see_through, 0);
    }

    #[test]
    fn floor_i64_is_the_floor_cast() {
        let specials = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            -1.0,
            -1.5,
            2.0,
            1e300,
            -1e300,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            9.3e18,
            -9.3e18,
            (1u64 << 63) as f64,
            -((1u64 << 63) as f64),
            9_223_372_036_854_774_784.0,
            -4503599627370495.5,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let random =
            (0..10_000).map(|i| rng.random_range(-1e3..1e3) * if i % 2 == 0 { 1.0 } else { 1e-3 });
        for x in specials.into_iter().chain(random) {
            assert_eq!(floor_i64(x), x.floor() as i64, "{x}");
        }
    }

    /// A scan of `cols` × `rows` directions over ±`half_rad` across and up, row after row (as a
    /// depth image or a LiDAR gives them): a wall behind, and a box `near_m` away whose front has a
    /// random hole, with (`noisy`) dropouts (NaN), returns at infinity, points behind the eye and
    /// stray returns. The box's points are the cluster.
    fn scan(
        seed: u64,
        cols: usize,
        rows: usize,
        near_m: f32,
        noisy: bool,
    ) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let half = 0.6f32;
        let (box_u, box_v) = (
            rng.random_range(-0.3..0.1f32),
            rng.random_range(-0.3..0.1f32),
        );
        let size = rng.random_range(0.1..0.25f32);
        let hole = [rng.random_range(0.0..0.5f32), rng.random_range(0.0..0.5f32)];
        let (mut frame, mut cluster) = (Vec::new(), Vec::new());
        for r in 0..rows {
            for c in 0..cols {
                let u = -half + 2.0 * half * c as f32 / cols as f32;
                let v = -half + 2.0 * half * r as f32 / rows as f32;
                let (du, dv) = (u - box_u, v - box_v);
                let in_box = (0.0..size).contains(&du) && (0.0..size).contains(&dv);
                let in_hole = in_box
                    && (hole[0] * size..(hole[0] + 0.3) * size).contains(&du)
                    && (hole[1] * size..(hole[1] + 0.4) * size).contains(&dv);
                let depth = if in_box && !in_hole {
                    near_m + rng.random_range(0.0..0.02)
                } else {
                    rng.random_range(2.5..3.5f32)
                };
                // The sensor looks along +x, y left, z up.
                let p = [depth, -u * depth, v * depth];
                let p = match if noisy { rng.random_range(0..200) } else { 5 } {
                    0 => [f32::NAN; 3],
                    1 => [p[0], f32::NAN, p[2]],
                    2 => [f32::INFINITY, p[1], p[2]],
                    3 => [-p[0], p[1], p[2]],
                    4 => [rng.random_range(0.2..1.0), p[1], p[2]],
                    _ => p,
                };
                if in_box && !in_hole && p == [depth, -u * depth, v * depth] {
                    cluster.push(p);
                }
                frame.push(p);
            }
        }
        (frame, cluster)
    }

    #[test]
    fn the_blocked_fill_is_the_full_scan() {
        let mut full = Silhouette::default();
        let mut blocked = Silhouette::default();
        let (mut measured, mut see_through) = (0, 0);
        for seed in 0..40 {
            let (cols, rows) = (97 + seed as usize % 7, 83);
            let (frame, cluster) = scan(seed, cols, rows, 1.0 + seed as f32 * 0.05, true);
            let cell = [0.01, 0.02, 0.035][seed as usize % 3];
            let up = Vector3::new(0.05 * (seed as f64 % 3.0 - 1.0), 0.0, 1.0);
            blocked.new_frame();
            for margin in [0.05, 0.5] {
                let want = full.fill(&cluster, &frame, &up, cell, margin);
                assert_eq!(
                    blocked.fill_frame(&cluster, &frame, &up, cell, margin),
                    want
                );
                // A part of the cluster, against the same frame's blocks.
                let part = &cluster[..cluster.len() / 2];
                let want_part = full.fill(part, &frame, &up, cell, margin);
                assert_eq!(
                    blocked.fill_frame(part, &frame, &up, cell, margin),
                    want_part
                );
                if let Some(f) = want {
                    measured += 1;
                    see_through += usize::from(f.see_through > 0);
                }
            }
            // The same buffer with other returns is a new frame.
            let mut moved = frame.clone();
            moved.iter_mut().for_each(|p| p[0] *= 0.5);
            blocked.new_frame();
            assert_eq!(
                blocked.fill_frame(&cluster, &moved, &up, cell, 0.05),
                full.fill(&cluster, &moved, &up, cell, 0.05)
            );
            // Returns in no order: every block reaches every outline.
            let mut shuffled = frame.clone();
            shuffled.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
            blocked.new_frame();
            assert_eq!(
                blocked.fill_frame(&cluster, &shuffled, &up, cell, 0.05),
                full.fill(&cluster, &frame, &up, cell, 0.05)
            );
        }
        // The scenes measure holes: the comparison is not only of full outlines.
        assert!(
            measured >= 60 && see_through >= 30,
            "{measured} {see_through}"
        );
    }

    #[test]
    fn most_blocks_of_a_scan_are_skipped() {
        let (frame, cluster) = scan(3, 200, 150, 1.0, false);
        let up = Vector3::z();
        let mut s = Silhouette::default();
        let outline = s.outline(&cluster, &up, 0.02, 0.05).unwrap();
        s.blocks.index(&frame);
        let cone = outline.cone();
        let reached = s
            .blocks
            .bounds
            .iter()
            .filter(|b| outline.may_reach(&cone, b))
            .count();
        let total = s.blocks.bounds.len();
        // The box spans at most a fifth of the scan across and up.
        assert!(reached > 0 && reached * 4 < total, "{reached} of {total}");
    }

    #[test]
    fn degenerate_clusters_are_not_measured() {
        let mut s = Silhouette::default();
        assert_eq!(s.fill(&[], &[], &UP, CELL, 0.05), None);
        // Straight above the eye: no horizontal direction across the line of sight.
        assert_eq!(s.fill(&[[0.0, 0.0, 1.0]], &[], &UP, CELL, 0.05), None);
        // A wall 20 m wide at 1 m spans more cells than the grid allows.
        let huge = [[1.0, -10.0, 0.0], [1.0, 10.0, 0.0]];
        assert_eq!(s.fill(&huge, &[], &UP, CELL, 0.05), None);
    }
}
