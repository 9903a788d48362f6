//! The robot as built: no built robot is exactly its description. A scenario's robot can deviate
//! from its URDF by a smooth radius deviation of its outline (its bumper), drawn once per run from
//! the scenario's seed and the prior given here ([`crate::robot::OutlineDeviation`], the tracker's
//! GP extent prior in closed form).
//!
//! The tracker keeps the description; the simulator renders the robot as built, and the evaluation
//! takes its truth footprint from it. The draw is a pure function of (seed, prior), so a saved
//! scenario reruns to the same robot.

use serde::{Deserialize, Serialize};

use super::noise::NoiseKey;
use crate::robot::{HARMONICS, OutlineDeviation, RobotModel};

/// The frame index whose noise stream draws the build (no frame of a run reaches it).
const BUILD_STREAM: u64 = u64::MAX;

/// The tolerance of a built robot's outline: a GP on the circle (docs/tracker.md, "GP on the
/// circle"), k(θ, θ') = σ_f² exp(−2 sin²((θ − θ')/2) / l²) + σ_r².
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AsBuilt {
    /// σ_f, the smooth deviation's std, in m (0.002: the sensor presets' extent prior).
    pub sigma_f_m: f64,
    /// σ_r, the std of a deviation common to the whole outline (the overall size), in m (0.001).
    pub sigma_r_m: f64,
    /// l, the length scale, in rad (π/6, the paper's).
    pub length_scale_rad: f64,
    /// The seed of the build; absent: the scenario's seed (each noise seed builds another robot).
    /// Set, it keeps one robot across noise seeds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

impl Default for AsBuilt {
    /// The sensor presets' extent prior: the robot is built to the tolerance the tracker assumes.
    fn default() -> Self {
        Self {
            sigma_f_m: 0.002,
            sigma_r_m: 0.001,
            length_scale_rad: std::f64::consts::PI / 6.0,
            seed: None,
        }
    }
}

impl AsBuilt {
    /// Checks the parameters; the message names the key.
    pub fn check(&self) -> Result<(), String> {
        let ok = |v: f64| v.is_finite() && (0.0..=0.05).contains(&v);
        if !ok(self.sigma_f_m) {
            return Err(format!(
                "sigma_f_m must be in [0, 0.05] m, got {}",
                self.sigma_f_m
            ));
        }
        if !ok(self.sigma_r_m) {
            return Err(format!(
                "sigma_r_m must be in [0, 0.05] m, got {}",
                self.sigma_r_m
            ));
        }
        // Shorter scales need more harmonics than a deviation carries.
        if !(self.length_scale_rad.is_finite() && self.length_scale_rad >= 0.3) {
            return Err(format!(
                "length_scale_rad must be at least 0.3 rad ({HARMONICS} harmonics carry the deviation), got {}",
                self.length_scale_rad
            ));
        }
        Ok(())
    }

    /// The deviation of run `seed`'s robot (the build's own seed when set).
    pub fn draw(&self, seed: u64) -> Option<OutlineDeviation> {
        let seed = self.seed.unwrap_or(seed);
        let stream = NoiseKey { seed }.frame(BUILD_STREAM);
        let mut i = 0;
        OutlineDeviation::draw(
            self.sigma_f_m,
            self.sigma_r_m,
            self.length_scale_rad,
            || {
                i += 1;
                stream.ray(i).normal()
            },
        )
    }

    /// `model` as built in run `seed`; the message says why it cannot be.
    pub fn build(&self, model: &RobotModel, seed: u64) -> Result<RobotModel, String> {
        let deviation = self
            .draw(seed)
            .ok_or_else(|| format!("bad prior {self:?}"))?;
        model.as_built(deviation).ok_or_else(|| {
            format!(
                "robot `{}` has no upright cylinder on its body axis (the outline an as-built deviation changes), or the deviation (≤ {:.4} m) exceeds its radius",
                model.name,
                deviation.bound_m()
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_build_is_a_pure_function_of_the_seed_and_differs_between_seeds() {
        let prior = AsBuilt::default();
        let robot = RobotModel::turtlebot4();
        let a = prior.build(&robot, 3).unwrap();
        assert_eq!(a, prior.build(&robot, 3).unwrap());
        assert_ne!(a, prior.build(&robot, 4).unwrap());
        let kept = AsBuilt {
            seed: Some(3),
            ..prior
        };
        assert_eq!(kept.build(&robot, 4).unwrap(), a);
        // A millimetre-scale deviation of the bumper only.
        let d = a.outline_deviation.unwrap();
        assert!(d.bound_m() < 0.02 && d.bound_m() > 1e-5, "{d:?}");
        assert_eq!(a.outline_parts().iter().filter(|p| **p).count(), 1);
        // The footprint follows it: its radius at angle 0 is 0.171 + δ(0).
        let fp = a.footprint(64);
        let r0 = fp
            .iter()
            .filter(|p| p[1].abs() < 1e-9 && p[0] > 0.0)
            .map(|p| p[0])
            .fold(0.0, f64::max);
        assert!((r0 - (0.171 + d.at(0.0))).abs() < 1e-9, "{r0}");
    }

    /// Over many seeds the drawn radius at one angle has the prior's variance σ_f² + σ_r², and two
    /// angles l apart the kernel's covariance.
    #[test]
    fn draws_have_the_prior_covariance() {
        let prior = AsBuilt::default();
        let n = 4000;
        let (mut s00, mut s01) = (0.0, 0.0);
        for seed in 0..n {
            let d = prior.draw(seed).unwrap();
            let (a, b) = (d.at(0.4), d.at(0.4 + prior.length_scale_rad));
            s00 += a * a;
            s01 += a * b;
        }
        let (v, c) = (s00 / n as f64, s01 / n as f64);
        let sf2 = prior.sigma_f_m.powi(2);
        let sr2 = prior.sigma_r_m.powi(2);
        let half = (prior.length_scale_rad / 2.0).sin();
        let k01 = sf2 * (-2.0 * half * half / prior.length_scale_rad.powi(2)).exp() + sr2;
        // 4000 draws: the variance's relative std is √(2/4000) ≈ 2.2 %.
        assert!((v / (sf2 + sr2) - 1.0).abs() < 0.08, "{v}");
        assert!((c / k01 - 1.0).abs() < 0.1, "{c} vs {k01}");
    }

    #[test]
    fn bad_priors_and_robots_without_an_outline_are_errors() {
        let bad = AsBuilt {
            length_scale_rad: 0.1,
            ..AsBuilt::default()
        };
        assert!(bad.check().unwrap_err().contains("length_scale_rad"));
        assert!(
            AsBuilt {
                sigma_f_m: f64::NAN,
                ..AsBuilt::default()
            }
            .check()
            .unwrap_err()
            .contains("sigma_f_m")
        );
        let boxy = RobotModel::from_urdf_str(
            r#"<robot name="boxy"><link name="b"><collision><origin xyz="0 0 0.1"/>
               <geometry><box size="0.3 0.3 0.2"/></geometry></collision></link></robot>"#,
            std::path::Path::new("boxy.urdf"),
        )
        .unwrap();
        let e = AsBuilt::default().build(&boxy, 0).unwrap_err();
        assert!(e.contains("boxy") && e.contains("upright cylinder"), "{e}");
    }
}
