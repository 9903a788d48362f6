//! Geometric features of a box (paper section 3.1) and the detection cost against a prior.
//!
//! Features of edges l1 ≥ l2 ≥ l3: `[l1, l2, l3, var(l1, l2, l3), l1·l2, l1·l3, l2·l3]`, the variance
//! being the population variance. Cost: `J = Σ w_i |f_i − f_p,i|`.

use crate::robot::RobotModel;

/// The seven features of a box with these edge lengths (sorted here, so any order is accepted).
pub fn box_features(edges_m: [f64; 3]) -> [f64; 7] {
    let mut l = edges_m;
    l.sort_by(|a, b| b.total_cmp(a));
    let mean = (l[0] + l[1] + l[2]) / 3.0;
    let var = l.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / 3.0;
    [l[0], l[1], l[2], var, l[0] * l[1], l[0] * l[2], l[1] * l[2]]
}

/// The seven prior features f_p of a robot description: those of the box around the union of its
/// collision primitives (paper section 3.1).
pub fn prior_features(robot: &RobotModel) -> [f64; 7] {
    box_features(robot.box_edges())
}

/// The weighted L1 detection cost `J = Σ w_i |f_i − f_p,i|`.
pub fn cost(features: &[f64; 7], prior: &[f64; 7], weights: &[f64; 7]) -> f64 {
    features
        .iter()
        .zip(prior)
        .zip(weights)
        .map(|((f, p), w)| w * (f - p).abs())
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_box_gives_the_paper_prior() {
        let f = box_features([0.21, 0.39, 0.33]);
        let paper = [0.39, 0.33, 0.21, 0.005, 0.13, 0.08, 0.07];
        for (a, b) in f.iter().zip(paper) {
            assert!((a - b).abs() <= 0.002, "{f:?}");
        }
        assert_eq!(cost(&paper, &paper, &[1.0; 7]), 0.0);
    }

    #[test]
    fn cost_is_weighted_l1() {
        let a = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let b = [0.0; 7];
        let w = [0.5, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0];
        assert_eq!(cost(&a, &b, &w), 0.5);
    }
}
