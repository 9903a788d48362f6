//! Where one labelled object's points go through a frame's detection (the simulator labels the
//! robot's points 1): counts per stage, to tell which stage loses a robot that shows points but
//! gives no candidate. A diagnostic beside [`Detector::detect`]; it changes nothing the detector does.

use std::collections::{HashMap, HashSet};

use super::{Detector, FrameDetection, fit_box, height_above};
use crate::cloud::PointCloud;
use crate::detect::NOISE;

/// The labelled points of one frame, stage by stage.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StageTrace {
    /// Labelled points in the cloud.
    pub input: usize,
    /// ... inside the operation area.
    pub in_area: usize,
    /// ... and farther than γ2 from the ground plane.
    pub above_ground: usize,
    /// ... and not above the height cap: what DBSCAN clusters.
    pub clustered: usize,
    /// DBSCAN's verdict on them: core, border and noise points.
    pub core: usize,
    pub border: usize,
    pub noise: usize,
    /// The clusters holding labelled points, most labelled points first: (cluster size, labelled
    /// points in it, longest box edge l1 in metres).
    pub clusters: Vec<(usize, usize, f64)>,
    /// Labelled points in candidates (clusters or stacks that passed the size filters).
    pub in_candidates: usize,
    /// The candidate holding most labelled points: (index into the candidates, labelled points).
    pub best_candidate: Option<(usize, usize)>,
}

impl Detector {
    /// [`Detector::detect`] on `cloud`, and where the points labelled `label` went.
    pub fn detect_traced(&mut self, cloud: &PointCloud, label: u8) -> (FrameDetection, StageTrace) {
        let found = self.detect(cloud);
        let mut t = StageTrace::default();
        let Some(labels) = &cloud.labels else {
            return (found, t);
        };
        // The crop's own tests, in its order, so that kept point k is input point kept_input[k].
        let mut kept_input = Vec::with_capacity(self.kept.len());
        for (i, p) in cloud.points.iter().enumerate() {
            let mine = labels[i] == label;
            t.input += usize::from(mine);
            if !self.area.contains(p) {
                continue;
            }
            t.in_area += usize::from(mine);
            let h = height_above(&self.plane, p);
            if h.abs() > self.remove_m {
                t.above_ground += usize::from(mine);
            }
            if h.abs() > self.remove_m && h <= self.max_height_m {
                kept_input.push(i);
            }
        }
        let dbscan_labels = self.dbscan.labels();
        let core = self.dbscan.is_core();
        let mut per_cluster: HashMap<i32, usize> = HashMap::new();
        let mut mine_points = HashSet::new();
        for (k, &i) in kept_input.iter().enumerate() {
            if labels[i] != label {
                continue;
            }
            t.clustered += 1;
            mine_points.insert(cloud.points[i].map(f32::to_bits));
            match (dbscan_labels[k], core[k]) {
                (NOISE, _) => t.noise += 1,
                (c, true) => {
                    t.core += 1;
                    *per_cluster.entry(c).or_default() += 1;
                }
                (c, false) => {
                    t.border += 1;
                    *per_cluster.entry(c).or_default() += 1;
                }
            }
        }
        t.clusters = per_cluster
            .into_iter()
            .map(|(c, n)| {
                let members = self.dbscan.members(c as usize);
                let points: Vec<[f32; 3]> =
                    members.iter().map(|&m| self.kept[m as usize]).collect();
                let l1 = fit_box(&points).map_or(0.0, |b| b.edges_m[0]);
                (members.len(), n, l1)
            })
            .collect();
        t.clusters.sort_by(|a, b| b.1.cmp(&a.1).then(b.0.cmp(&a.0)));
        for c in 0..found.candidates.len() {
            let n = self
                .candidate_points(c)
                .iter()
                .filter(|p| mine_points.contains(&p.map(f32::to_bits)))
                .count();
            t.in_candidates += n;
            if n > 0 && t.best_candidate.is_none_or(|(_, best)| n > best) {
                t.best_candidate = Some((c, n));
            }
        }
        (found, t)
    }
}
