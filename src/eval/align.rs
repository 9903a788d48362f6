//! Aligning a robot's own odometry with the tracks: the SE(2) odom → floor transform and the clock
//! offset, so odometry can serve as ground truth.
//!
//! Takes the tracks' (stamp, floor-frame position) and the odometry poses (stamp, odom-frame
//! position and heading); gives the time offset (odometry time = track time + offset), the
//! transform `floor_from_odom` and the RMS residual. For a given offset the transform is the
//! closed-form least-squares rigid fit in 2-D (Umeyama 1991, "Least-squares estimation of
//! transformation parameters between two point patterns", without scale; Horn 1987 in the plane):
//! yaw = atan2(Σ a×b, Σ a·b) over the centred pairs, t = mean(b) − R mean(a). The offset is a 1-D
//! search over [−max, max] — a grid of `step`, then golden-section refinement around the best grid
//! point — with the odometry interpolated linearly at each track stamp.

use crate::geometry::wrap_angle;

/// A rigid planar transform: p' = R(yaw) p + t.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Se2 {
    pub yaw_rad: f64,
    pub t_m: [f64; 2],
}

impl Se2 {
    /// Applies the transform to a point.
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        [
            c * p[0] - s * p[1] + self.t_m[0],
            s * p[0] + c * p[1] + self.t_m[1],
        ]
    }
}

/// One odometry pose in its own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdomSample {
    pub stamp_s: f64,
    pub x_m: f64,
    pub y_m: f64,
    pub heading_rad: f64,
}

/// The alignment found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment {
    /// Odometry time = track time + this.
    pub time_offset_s: f64,
    pub floor_from_odom: Se2,
    /// RMS distance between the tracks and the transformed odometry (m).
    pub residual_rms_m: f64,
    /// Track positions paired with odometry.
    pub pairs: usize,
}

/// The least-squares rigid transform taking `a[i]` onto `b[i]`; `None` for fewer than two pairs or
/// coincident points (the yaw is then undefined).
pub fn fit_se2(a: &[[f64; 2]], b: &[[f64; 2]]) -> Option<Se2> {
    let n = a.len().min(b.len());
    if n < 2 {
        return None;
    }
    let mean = |p: &[[f64; 2]]| {
        let s = p[..n]
            .iter()
            .fold([0.0, 0.0], |s, q| [s[0] + q[0], s[1] + q[1]]);
        [s[0] / n as f64, s[1] / n as f64]
    };
    let (ma, mb) = (mean(a), mean(b));
    let (mut dot, mut cross) = (0.0, 0.0);
    for (p, q) in a[..n].iter().zip(&b[..n]) {
        let (ax, ay) = (p[0] - ma[0], p[1] - ma[1]);
        let (bx, by) = (q[0] - mb[0], q[1] - mb[1]);
        dot += ax * bx + ay * by;
        cross += ax * by - ay * bx;
    }
    if dot.hypot(cross) < 1e-12 {
        return None;
    }
    let yaw_rad = cross.atan2(dot);
    let (s, c) = yaw_rad.sin_cos();
    Some(Se2 {
        yaw_rad,
        t_m: [
            mb[0] - (c * ma[0] - s * ma[1]),
            mb[1] - (s * ma[0] + c * ma[1]),
        ],
    })
}

/// The odometry pose at `stamp_s`, linear between the samples around it (heading along the shorter
/// arc); `None` outside the samples. `odom` must be sorted by stamp.
pub fn interpolate(odom: &[OdomSample], stamp_s: f64) -> Option<OdomSample> {
    let i = odom.partition_point(|o| o.stamp_s < stamp_s);
    let b = odom.get(i)?;
    if b.stamp_s == stamp_s {
        return Some(*b);
    }
    let a = odom.get(i.checked_sub(1)?)?;
    let w = (stamp_s - a.stamp_s) / (b.stamp_s - a.stamp_s);
    Some(OdomSample {
        stamp_s,
        x_m: a.x_m + w * (b.x_m - a.x_m),
        y_m: a.y_m + w * (b.y_m - a.y_m),
        heading_rad: wrap_angle(a.heading_rad + w * wrap_angle(b.heading_rad - a.heading_rad)),
    })
}

/// The best transform for one offset and its residual.
fn fit_at(track: &[(f64, [f64; 2])], odom: &[OdomSample], offset_s: f64) -> Option<Alignment> {
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for &(t, p) in track {
        if let Some(o) = interpolate(odom, t + offset_s) {
            a.push([o.x_m, o.y_m]);
            b.push(p);
        }
    }
    let se2 = fit_se2(&a, &b)?;
    let sq: f64 = a
        .iter()
        .zip(&b)
        .map(|(p, q)| {
            let r = se2.apply(*p);
            (r[0] - q[0]).powi(2) + (r[1] - q[1]).powi(2)
        })
        .sum();
    Some(Alignment {
        time_offset_s: offset_s,
        floor_from_odom: se2,
        residual_rms_m: (sq / a.len() as f64).sqrt(),
        pairs: a.len(),
    })
}

/// Aligns odometry to the tracks: offset in [−`max_offset_s`, `max_offset_s`] (grid `step_s`, then
/// golden-section refinement), transform by [`fit_se2`]. At least half the track positions must pair
/// with odometry, so an offset cannot win by discarding most of the run.
pub fn align(
    track: &[(f64, [f64; 2])],
    odom: &[OdomSample],
    max_offset_s: f64,
    step_s: f64,
) -> Result<Alignment, String> {
    if !(max_offset_s >= 0.0 && step_s > 0.0 && max_offset_s.is_finite()) {
        return Err(format!(
            "time offset bound {max_offset_s} s and step {step_s} s must be finite, bound >= 0, step > 0"
        ));
    }
    let min_pairs = track.len().div_ceil(2).max(3);
    let cost = |off: f64| {
        fit_at(track, odom, off)
            .filter(|a| a.pairs >= min_pairs)
            .map_or(f64::INFINITY, |a| a.residual_rms_m)
    };
    let steps = (max_offset_s / step_s).ceil() as i64;
    let mut best = (f64::INFINITY, 0.0);
    for k in -steps..=steps {
        let off = (k as f64 * step_s).clamp(-max_offset_s, max_offset_s);
        let c = cost(off);
        if c < best.0 {
            best = (c, off);
        }
    }
    if !best.0.is_finite() {
        return Err(format!(
            "odometry and tracks do not overlap in time for at least {min_pairs} track positions \
             (within ±{max_offset_s} s)"
        ));
    }
    // Golden section on [best − step, best + step]: the grid point brackets the minimum.
    let (mut lo, mut hi) = (
        (best.1 - step_s).max(-max_offset_s),
        (best.1 + step_s).min(max_offset_s),
    );
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..60 {
        let (m1, m2) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if cost(m1) < cost(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    let refined = 0.5 * (lo + hi);
    let off = if cost(refined) <= best.0 {
        refined
    } else {
        best.1
    };
    fit_at(track, odom, off).ok_or_else(|| "no alignment".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A curving path sampled at 50 Hz (odometry) and its floor-frame view at 10 Hz (tracks).
    fn scene(floor_from_odom: Se2, offset_s: f64) -> (Vec<(f64, [f64; 2])>, Vec<OdomSample>) {
        let path = |t: f64| [0.3 * t, 0.5 * (0.4 * t).sin()];
        let odom: Vec<OdomSample> = (0..=1000)
            .map(|k| {
                let t = k as f64 * 0.02;
                let p = path(t);
                OdomSample {
                    stamp_s: t,
                    x_m: p[0],
                    y_m: p[1],
                    heading_rad: 0.0,
                }
            })
            .collect();
        let track = (10..190)
            .map(|k| {
                let t = k as f64 * 0.1;
                (t - offset_s, floor_from_odom.apply(path(t)))
            })
            .collect();
        (track, odom)
    }

    #[test]
    fn too_few_or_coincident_points_have_no_fit() {
        assert_eq!(fit_se2(&[], &[]), None);
        assert_eq!(fit_se2(&[[1.0, 2.0]], &[[0.0, 0.0]]), None);
        assert_eq!(fit_se2(&[[1.0, 2.0]; 5], &[[3.0, 0.0]; 5]), None);
        assert!(interpolate(&[], 1.0).is_none());
    }

    #[test]
    fn fit_recovers_an_exact_transform() {
        let x = Se2 {
            yaw_rad: 2.5,
            t_m: [-1.0, 4.0],
        };
        let a = [[0.0, 0.0], [1.0, 0.0], [0.3, 2.0], [-1.0, 0.5]];
        let b: Vec<[f64; 2]> = a.iter().map(|p| x.apply(*p)).collect();
        let f = fit_se2(&a, &b).unwrap();
        assert!((f.yaw_rad - 2.5).abs() < 1e-12);
        assert!((f.t_m[0] + 1.0).abs() < 1e-12 && (f.t_m[1] - 4.0).abs() < 1e-12);
    }

    #[test]
    fn heading_interpolates_along_the_short_arc() {
        let o = |t: f64, h: f64| OdomSample {
            stamp_s: t,
            x_m: 0.0,
            y_m: 0.0,
            heading_rad: h,
        };
        let m = interpolate(&[o(0.0, 3.0), o(1.0, -3.0)], 0.5).unwrap();
        assert!((m.heading_rad.abs() - std::f64::consts::PI).abs() < 1e-9);
    }

    #[test]
    fn align_recovers_offset_and_transform() {
        let x = Se2 {
            yaw_rad: 0.7,
            t_m: [1.5, -0.8],
        };
        let (track, odom) = scene(x, 0.237);
        let a = align(&track, &odom, 1.0, 0.02).unwrap();
        assert!((a.time_offset_s - 0.237).abs() < 1e-3, "{a:?}");
        assert!((a.floor_from_odom.yaw_rad - 0.7).abs() < 1e-4, "{a:?}");
        assert!((a.floor_from_odom.t_m[0] - 1.5).abs() < 1e-3, "{a:?}");
        assert!((a.floor_from_odom.t_m[1] + 0.8).abs() < 1e-3, "{a:?}");
        assert!(a.residual_rms_m < 1e-3, "{a:?}");
        // An offset outside the bound is not found; no overlap at all is an error.
        let e = align(&track, &odom[..3], 1.0, 0.02).unwrap_err();
        assert!(e.contains("do not overlap"), "{e}");
        assert!(align(&track, &odom, -1.0, 0.02).is_err());
    }
}
