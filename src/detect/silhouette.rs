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
        Some((
            w,
            (u / self.cell).floor() as i64,
            (v / self.cell).floor() as i64,
        ))
    }
}

impl Silhouette {
    /// The fill of `cluster`'s outline, seen from the origin with `up` the floor's normal (both in
    /// the same frame), against the returns `others` (any points of the frame; the cluster's own
    /// among them are ignored); cells `cell_rad` wide, depth margin `margin_m`. `None` when the
    /// cluster is empty, has a point behind the eye, lies straight above or below it, or spans more
    /// than [`MAX_CELLS_PER_SIDE`] cells.
    pub fn fill<'a>(
        &mut self,
        cluster: &[[f32; 3]],
        others: impl IntoIterator<Item = &'a [f32; 3]>,
        up: &Vector3<f64>,
        cell_rad: f64,
        margin_m: f64,
    ) -> Option<Fill> {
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
        for p in cluster {
            let (w, u, v) = frame.project(p)?;
            (u_lo, u_hi, v_lo, v_hi) = (u_lo.min(u), u_hi.max(u), v_lo.min(v), v_hi.max(v));
            (near, far) = (near.min(w), far.max(w));
        }
        let (width, height) = (u_hi - u_lo + 1, v_hi - v_lo + 1);
        if width > MAX_CELLS_PER_SIDE || height > MAX_CELLS_PER_SIDE {
            return None;
        }
        let index = |u: i64, v: i64| ((u - u_lo) * height + (v - v_lo)) as usize;
        self.cells.clear();
        self.cells.resize((width * height) as usize, OPEN);
        for p in cluster {
            let (_, u, v) = frame.project(p)?;
            self.cells[index(u, v)] = OCCUPIED;
        }
        // Most returns of a frame lie outside the outline's directions: they are left out by
        // comparing p·e₁ and p·e₂ with the outline's bounds scaled by p·d (in f32, no division),
        // and only those inside are projected exactly.
        let f32v = |v: &Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
        let (d32, e1_32, e2_32) = (f32v(&frame.d), f32v(&frame.e1), f32v(&frame.e2));
        let dot = |a: &[f32; 3], b: &[f32; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let slack = 1.0 + 1e-4;
        let bounds = [u_lo, u_hi + 1, v_lo, v_hi + 1].map(|k| (k as f64 * cell_rad) as f32);
        for q in others {
            let w = dot(q, &d32);
            if w <= 1e-6 {
                continue;
            }
            let (a, b) = (dot(q, &e1_32), dot(q, &e2_32));
            let (lo_u, hi_u) = (bounds[0] * w, bounds[1] * w);
            let (lo_v, hi_v) = (bounds[2] * w, bounds[3] * w);
            let pad = |x: f32| x.abs() * (slack - 1.0) + 1e-6;
            if a < lo_u - pad(lo_u)
                || a > hi_u + pad(hi_u)
                || b < lo_v - pad(lo_v)
                || b > hi_v + pad(hi_v)
            {
                continue;
            }
            let Some((w, u, v)) = frame.project(q) else {
                continue;
            };
            if u < u_lo || u > u_hi || v < v_lo || v > v_hi {
                continue;
            }
            let cell = &mut self.cells[index(u, v)];
            // A cell some ray passed through while another return in it lies in front of the
            // cluster says nothing: the hiding return wins.
            if (*cell == OPEN || *cell == SEE_THROUGH) && w < near - margin_m {
                *cell = HIDDEN;
            } else if *cell == OPEN && w > far + margin_m {
                *cell = SEE_THROUGH;
            }
        }
        let occupied = self.cells.iter().filter(|&&c| c == OCCUPIED).count();
        let see_through = self.cells.iter().filter(|&&c| c == SEE_THROUGH).count();
        Some(Fill {
            occupied,
            see_through,
            size: [width as usize, height as usize],
        })
    }

    /// The bytes reserved by the grid (at most [`MAX_CELLS_PER_SIDE`]² cells).
    pub fn reserved_bytes(&self) -> usize {
        self.cells.capacity()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
