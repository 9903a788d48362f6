//! A long run of the track manager on hostile input: gaps of up to a minute, empty frames, frames of
//! pure clutter, outliers 10 m away, NaN points, duplicated and out-of-order stamps, and stamps
//! around 2³² s. Every frame: no panic, no NaN in the output, the reported covariance symmetric
//! positive definite, track ids never reused, the number of tracks bounded by
//! `tracker.manager.max_tracks` (which bounds the manager's per-frame buffers).
//!
//! The short version runs in the normal test run (10⁵ frames, a few seconds); the long one, 10⁶
//! frames at 30 Hz (over 9 hours of data), with `cargo test --release --test integration soak:: -- --ignored`.
//! Measured on the shared 2-core machine (release, `nice`, a clean-clone CI run beside it): 137 s
//! wall for the long one.

use rand::{RngExt, SeedableRng};
use startrack::{FloorFrame, Offer, Plane, RobotModel, TrackError, TrackManager, TrackerConfig};

/// Sensor-frame points (Cube convention, floor at z = −1) of the sensor-facing half of a 0.17 m
/// cylinder at floor (x, y) at bumper height, with 1 cm noise.
fn cylinder(x: f64, y: f64, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<[f32; 3]> {
    let towards = (-y).atan2(-x);
    (0..80)
        .map(|j| {
            let a = towards + std::f64::consts::PI * (j as f64 / 79.0 - 0.5);
            let mut g = || (rng.random::<f64>() - 0.5) * 0.02;
            let (px, py) = (x + 0.17 * a.cos() + g(), y + 0.17 * a.sin() + g());
            [(-py) as f32, px as f32, (0.05 - 1.0) as f32]
        })
        .collect()
}

fn soak(frames: usize, seed: u64) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let config = TrackerConfig::default();
    let mut manager = TrackManager::new(&config, &RobotModel::turtlebot4()).unwrap();
    let plane = Plane::from_coefficients([0.0, 0.0, 1.0, 1.0]).unwrap();
    let floor = FloorFrame::new(&plane, &nalgebra::Vector3::y()).unwrap();
    // Stamps start near 2³² s: f64 still resolves them to well under a microsecond.
    let mut stamp_s = 4_294_967_000.0;
    let (mut robot_x, mut robot_y, mut heading) = (2.0f64, 0.0f64, 0.0f64);
    let mut max_id = 0u64;
    let mut rejected = 0usize;
    let mut max_tracks = 0usize;
    for frame in 0..frames {
        // Time: mostly 30 Hz, sometimes a repeat, a step back, or a gap of up to a minute.
        let r: f64 = rng.random();
        let next_s = if r < 0.01 {
            stamp_s
        } else if r < 0.02 {
            stamp_s - 0.5
        } else if r < 0.0205 {
            stamp_s + rng.random_range(1.0..60.0)
        } else {
            stamp_s + 1.0 / 30.0
        };
        // The robot wanders at 0.2 m/s inside a 4 m square.
        heading += rng.random_range(-0.05..0.05);
        robot_x = (robot_x + 0.2 / 30.0 * heading.cos()).clamp(0.5, 4.0);
        robot_y = (robot_y + 0.2 / 30.0 * heading.sin()).clamp(-2.0, 2.0);
        let mut clusters: Vec<(Vec<[f32; 3]>, [f64; 2], f64)> = Vec::new();
        let kind: f64 = rng.random();
        if kind >= 0.05 {
            clusters.push((
                cylinder(robot_x, robot_y, &mut rng),
                [robot_x, robot_y],
                0.2,
            ));
        }
        if kind < 0.1 {
            // Pure clutter: a few robot-sized blobs anywhere.
            for _ in 0..rng.random_range(1..6) {
                let (x, y) = (rng.random_range(0.5..4.0), rng.random_range(-2.0..2.0));
                clusters.push((cylinder(x, y, &mut rng), [x, y], rng.random_range(0.0..1.0)));
            }
        }
        if rng.random_bool(0.02) {
            // An outlier 10 m away.
            clusters.push((cylinder(10.0, 0.0, &mut rng), [10.0, 0.0], 0.5));
        }
        if rng.random_bool(0.01)
            && let Some(c) = clusters.first_mut()
        {
            c.0[0] = [f32::NAN, 0.0, -0.95];
            c.0[1] = [f32::INFINITY, f32::NAN, -0.95];
        }
        let offers: Vec<Offer> = clusters
            .iter()
            .map(|(points, centre_m, cost)| Offer {
                centre_m: *centre_m,
                cost: *cost,
                points,
                times: None,
                part: false,
            })
            .collect();
        match manager.step(frame, next_s, &offers, &floor) {
            Ok(out) => {
                stamp_s = next_s;
                for id in out.associations.iter().flatten() {
                    max_id = max_id.max(*id);
                }
                if let Some(e) = &out.track.estimate {
                    assert!(e.is_finite(), "frame {frame}: {e:?}");
                    let p = e.pos_cov();
                    assert!(
                        (p[(0, 1)] - p[(1, 0)]).abs() <= 1e-9 * p.norm(),
                        "frame {frame}"
                    );
                    assert!(
                        p[(0, 0)] > 0.0 && p.determinant() > 0.0,
                        "frame {frame}: {p}"
                    );
                    let h = out.track.heading_rad.expect("a heading with a track");
                    assert!(h.is_finite(), "frame {frame}");
                }
                max_tracks = max_tracks.max(manager.tracks().len());
                assert!(manager.tracks().len() <= config.manager.max_tracks);
            }
            Err(TrackError::TimeWentBackwards { .. }) => rejected += 1,
            Err(e) => panic!("frame {frame}: {e}"),
        }
        // Ids count up: a live track's id was handed out before, and never twice.
        let mut ids: Vec<u64> = manager.tracks().iter().map(|t| t.id).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(
            ids.len(),
            manager.tracks().len(),
            "frame {frame}: an id twice"
        );
        assert!(ids.iter().all(|&id| id <= max_id), "frame {frame}");
    }
    assert!(rejected > 0, "the stamps went backwards sometimes");
    eprintln!(
        "{frames} frames: {rejected} stamps refused, {max_id} track ids, at most {max_tracks} tracks"
    );
}

#[test]
fn a_hundred_thousand_hostile_frames() {
    soak(100_000, 1);
}

#[test]
#[ignore = "long: 10^6 frames; run with --ignored"]
fn a_million_hostile_frames() {
    soak(1_000_000, 2);
}
