//! Clusters stacked over one footprint are one candidate.
//!
//! DBSCAN joins points closer than ε, and a robot is not always one ε-connected surface as a sensor
//! samples it: the TurtleBot 4's top plate stands 0.1 m above its body on 12 mm standoffs, which the
//! Cube 1's pulses miss beyond a few metres, so the plate and the body come out as two clusters. Each
//! is then a worse match to the robot than either a robot-sized box in the room or the other part,
//! and the tracker is offered two candidates where one robot stands. On the random rooms of
//! `startrack bench-scenes` that split was the most common reason the Cube missed the robot (102 of
//! its 199 missed frames over 20 rooms, `examples/measure.rs` with `VERBOSE`).
//!
//! So before candidates are boxed and scored, clusters that one robot could be are grouped: two
//! groups merge when their boxes in the floor frame (axis-aligned, in x, y and height)
//!
//! - overlap horizontally: their shared horizontal box covers at least half of the smaller one's
//!   (a part standing over another has most of its footprint over it; a neighbour beside the robot,
//!   say a chair leg whose lower half the robot hides, touches it only along an edge; extents count
//!   at least the gap `gap_m`, ε, wide),
//! - lie one above the other: their height ranges overlap by at most `gap_m` (two objects side by
//!   side at the same height stay apart), and
//! - together span at most `span_m` along the floor axes and their diagonals (the robot's
//!   footprint diameter plus the sensor's noise on each side, [`super::Limits::stack_span_m`]): a
//!   merged group still fits on the robot's footprint.
//!
//! Only clusters that fit the span alone and do not reach below the floor by more than the gap take
//! part: the detector keeps points below the floor (paper Algorithm 1 drops only those within γ2 of
//! it), and where the fitted plane is a table top, the table's underside and the objects on it
//! would otherwise stack into a robot-sized box (PCL's `table_scene_mug_stereo_textured.pcd`,
//! `tests/detect.rs`).
//!
//! Pairs are merged greedily in cluster order, repeated until no pair merges, so the result does not
//! depend on which pair is tried first among those that still fit. A table leg under its top (cut by
//! the height cap) or four chair legs do not overlap horizontally and stay apart.

/// A cluster's bounds in the floor frame: the least and greatest x, y and height of its points, and
/// of the two diagonals (x ± y)/√2, so that [`FloorBox::span`] bounds its horizontal extent along
/// four directions, not just the two axes (an axis-aligned box alone lets a 0.48 m square hold a
/// 0.68 m diagonal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorBox {
    /// Least x, y, height, (x + y)/√2, (x − y)/√2.
    pub lo: [f64; 5],
    /// Greatest x, y, height, (x + y)/√2, (x − y)/√2.
    pub hi: [f64; 5],
}

impl FloorBox {
    /// The empty box (every bound the wrong way round), which [`FloorBox::add`] grows.
    pub const EMPTY: Self = Self {
        lo: [f64::INFINITY; 5],
        hi: [f64::NEG_INFINITY; 5],
    };

    /// Grows the box to hold `p` (x, y, height).
    #[inline]
    pub fn add(&mut self, p: [f64; 3]) {
        let q = [
            p[0],
            p[1],
            p[2],
            (p[0] + p[1]) * std::f64::consts::FRAC_1_SQRT_2,
            (p[0] - p[1]) * std::f64::consts::FRAC_1_SQRT_2,
        ];
        for ((lo, hi), v) in self.lo.iter_mut().zip(&mut self.hi).zip(q) {
            *lo = lo.min(v);
            *hi = hi.max(v);
        }
    }

    fn union(&self, other: &Self) -> Self {
        Self {
            lo: std::array::from_fn(|i| self.lo[i].min(other.lo[i])),
            hi: std::array::from_fn(|i| self.hi[i].max(other.hi[i])),
        }
    }

    /// The largest horizontal extent over the four directions it bounds.
    pub fn span(&self) -> f64 {
        [0, 1, 3, 4]
            .iter()
            .map(|&i| self.hi[i] - self.lo[i])
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// True when the groups with boxes `a` and `b` are one robot's parts (the module docs' three tests).
fn stackable(a: &FloorBox, b: &FloorBox, span_m: f64, gap_m: f64) -> bool {
    // Extents at least the gap wide, so a thin part (a leg, a plate seen edge on) has an area.
    let extent = |lo: f64, hi: f64| (hi - lo).max(gap_m);
    let shared = |i: usize| {
        let (lo, hi) = (a.lo[i].max(b.lo[i]), a.hi[i].min(b.hi[i]));
        if hi < lo { 0.0 } else { extent(lo, hi) }
    };
    let area = |x: &FloorBox| extent(x.lo[0], x.hi[0]) * extent(x.lo[1], x.hi[1]);
    let over = shared(0) * shared(1) >= 0.5 * area(a).min(area(b));
    let height_overlap = a.hi[2].min(b.hi[2]) - a.lo[2].max(b.lo[2]);
    over && height_overlap <= gap_m && a.union(b).span() <= span_m
}

/// Groups clusters stacked over one footprint (the module docs), with buffers kept between frames.
#[derive(Debug, Default, Clone)]
pub struct Stacker {
    parent: Vec<usize>,
    boxes: Vec<FloorBox>,
    /// The clusters that may merge (their own span fits), in cluster order.
    open: Vec<usize>,
    /// The clusters ordered by group (the group's first cluster), then by cluster index.
    order: Vec<usize>,
    /// Where each group starts in `order`, and the end.
    starts: Vec<usize>,
}

impl Stacker {
    /// Groups the clusters whose floor boxes are `boxes` (one per cluster, in cluster order); read
    /// the groups with [`Stacker::groups`]. Groups are ordered by their first cluster. A span that
    /// is not finite merges none: every cluster is its own group.
    pub fn group(&mut self, boxes: &[FloorBox], span_m: f64, gap_m: f64) {
        let n = boxes.len();
        self.parent.clear();
        self.parent.extend(0..n);
        self.boxes.clear();
        self.boxes.extend_from_slice(boxes);
        self.open.clear();
        // A robot stands on the floor: a cluster reaching below it by more than the gap is no part.
        self.open.extend((0..n).filter(|&k| {
            span_m.is_finite() && boxes[k].span() <= span_m && boxes[k].lo[2] >= -gap_m
        }));
        let mut merged = true;
        while merged {
            merged = false;
            for a in 0..self.open.len() {
                for b in a + 1..self.open.len() {
                    let i = find(&mut self.parent, self.open[a]);
                    let j = find(&mut self.parent, self.open[b]);
                    if i == j || !stackable(&self.boxes[i], &self.boxes[j], span_m, gap_m) {
                        continue;
                    }
                    // The lower index stays the root, so a group is named by its first cluster.
                    let (root, child) = (i.min(j), i.max(j));
                    self.parent[child] = root;
                    self.boxes[root] = self.boxes[root].union(&self.boxes[child]);
                    merged = true;
                }
            }
        }
        for k in 0..n {
            find(&mut self.parent, k);
        }
        self.order.clear();
        self.order.extend(0..n);
        let parent = &self.parent;
        self.order.sort_by_key(|&k| (parent[k], k));
        self.starts.clear();
        if n == 0 {
            return;
        }
        for (at, &k) in self.order.iter().enumerate() {
            if at == 0 || parent[k] != parent[self.order[at - 1]] {
                self.starts.push(at);
            }
        }
        self.starts.push(n);
    }

    /// The number of groups of the last [`Stacker::group`].
    pub fn len(&self) -> usize {
        self.starts.len().saturating_sub(1)
    }

    /// True when the last [`Stacker::group`] had no clusters.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Group `g` (below [`Stacker::len`]) of the last [`Stacker::group`]: the indices of its
    /// clusters, ascending.
    pub fn members(&self, g: usize) -> &[usize] {
        &self.order[self.starts[g]..self.starts[g + 1]]
    }

    /// The heap bytes its buffers hold (capacity, not length).
    pub fn reserved_bytes(&self) -> usize {
        use crate::detect::heap_bytes as bytes;
        bytes(&self.parent)
            + bytes(&self.boxes)
            + bytes(&self.open)
            + bytes(&self.order)
            + bytes(&self.starts)
    }

    /// The groups of the last [`Stacker::group`], in order.
    pub fn groups(&self) -> impl Iterator<Item = &[usize]> {
        (0..self.len()).map(|g| self.members(g))
    }
}

/// The root of `k`, halving the path on the way.
fn find(parent: &mut [usize], mut k: usize) -> usize {
    while parent[k] != k {
        parent[k] = parent[parent[k]];
        k = parent[k];
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cuboid(lo: [f64; 3], hi: [f64; 3]) -> FloorBox {
        let mut b = FloorBox::EMPTY;
        for corner in 0..8 {
            b.add(std::array::from_fn(|i| {
                if corner & (1 << i) == 0 { lo[i] } else { hi[i] }
            }));
        }
        b
    }

    fn grouped(boxes: &[FloorBox]) -> Vec<Vec<usize>> {
        let mut s = Stacker::default();
        s.group(boxes, 0.45, 0.06);
        s.groups().map(<[usize]>::to_vec).collect()
    }

    #[test]
    fn a_plate_over_a_body_is_one_group_and_a_box_beside_it_is_not() {
        let body = cuboid([0.0, 0.0, 0.06], [0.3, 0.3, 0.2]);
        let plate = cuboid([0.02, 0.03, 0.3], [0.28, 0.27, 0.35]);
        let beside = cuboid([0.33, 0.0, 0.05], [0.6, 0.3, 0.35]);
        assert_eq!(grouped(&[body, beside, plate]), [vec![0, 2], vec![1]]);
    }

    #[test]
    fn parts_that_would_not_fit_on_the_footprint_stay_apart() {
        // Overlapping horizontally and stacked, but 0.5 m wide together.
        let low = cuboid([0.0, 0.0, 0.06], [0.3, 0.3, 0.2]);
        let high = cuboid([0.2, 0.0, 0.3], [0.5, 0.3, 0.35]);
        assert_eq!(grouped(&[low, high]), [vec![0], vec![1]]);
        // 0.4 m along both axes, within the span, but 0.57 m along the diagonal: not a footprint.
        let square = cuboid([0.0, 0.0, 0.06], [0.4, 0.4, 0.2]);
        let plate = cuboid([0.1, 0.1, 0.3], [0.3, 0.3, 0.35]);
        assert_eq!(grouped(&[square, plate]), [vec![0], vec![1]]);
        // A wall-sized cluster never merges.
        let wall = cuboid([0.0, 0.0, 0.0], [3.0, 0.1, 0.4]);
        let stub = cuboid([0.0, 0.0, 0.0], [0.1, 0.1, 0.1]);
        assert_eq!(grouped(&[wall, stub]), [vec![0], vec![1]]);
    }

    #[test]
    fn a_part_beside_the_robot_that_starts_where_its_top_ends_stays_apart() {
        // The camera's view of the robot's front, and a chair leg 2 cm beside it whose lower part
        // the robot hides: touching at a height boundary, but beside, not over.
        let front = cuboid([2.02, 0.28, 0.02], [2.25, 0.61, 0.25]);
        let leg = cuboid([2.27, 0.5, 0.24], [2.37, 0.57, 0.42]);
        assert_eq!(grouped(&[front, leg]).len(), 2);
    }

    #[test]
    fn chair_legs_side_by_side_stay_apart() {
        let leg = |x: f64, y: f64| cuboid([x, y, 0.05], [x + 0.03, y + 0.03, 0.4]);
        let legs = [leg(0.0, 0.0), leg(0.4, 0.0), leg(0.0, 0.4), leg(0.4, 0.4)];
        assert_eq!(grouped(&legs).len(), 4);
        // Two parts at the same height that touch horizontally: side by side, not stacked.
        let a = cuboid([0.0, 0.0, 0.05], [0.15, 0.3, 0.3]);
        let b = cuboid([0.17, 0.0, 0.05], [0.3, 0.3, 0.3]);
        assert_eq!(grouped(&[a, b]).len(), 2);
    }

    #[test]
    fn nothing_below_the_floor_joins_a_stack() {
        let under = cuboid([0.0, 0.0, -0.3], [0.3, 0.3, -0.1]);
        let over = cuboid([0.0, 0.0, 0.05], [0.3, 0.3, 0.2]);
        assert_eq!(grouped(&[under, over]), [vec![0], vec![1]]);
    }

    #[test]
    fn three_layers_merge_through_the_middle_one_in_any_order() {
        let low = cuboid([0.0, 0.0, 0.05], [0.3, 0.3, 0.1]);
        let mid = cuboid([0.05, 0.05, 0.18], [0.25, 0.25, 0.22]);
        let high = cuboid([0.0, 0.0, 0.3], [0.3, 0.3, 0.35]);
        assert_eq!(grouped(&[low, mid, high]), [vec![0, 1, 2]]);
        assert_eq!(grouped(&[high, low, mid]), [vec![0, 1, 2]]);
        // Empty input: no groups.
        assert!(grouped(&[]).is_empty());
    }
}
