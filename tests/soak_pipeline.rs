//! A long run of detection and tracking as `demo` runs them ([`startrack::Pipeline`] on simulated
//! frames), with hostile timing: runs of the paper's two paths and seeds back to back (the robot
//! jumps between runs, so tracks end and new ones start), gaps of up to a minute, empty frames,
//! frames cut to a few points, duplicated stamps and stamps that go back (refused, and the run goes
//! on), stamps from 2³² s. Every frame: no panic, no NaN in any output, the candidates and the
//! contour within their configured bounds, the live tracks at most `tracker.manager.max_tracks`,
//! and a track id that ended never comes back.
//!
//! The short version (2 000 Cube and 500 D435i frames, 14 s measured) runs in the normal test run; the
//! long one, 10⁴ frames per sensor, with
//! `cargo test --release --test integration soak_pipeline:: -- --ignored`.

use std::collections::BTreeSet;

use rand::{RngExt, SeedableRng};
use startrack::sim::{self, Scenario, Trajectory};
use startrack::{Config, Frame, Pipeline, RobotModel, Sensor};

/// What a soak found, for the report line.
#[derive(Debug, Default)]
struct Tally {
    frames: usize,
    refused: usize,
    tracked: usize,
    ids: usize,
    max_tracks: usize,
    max_candidates: usize,
    /// Resident memory after a fifth of the frames and at the end, in KiB (Linux only).
    rss_kib: Option<(u64, u64)>,
}

/// This process's resident memory in KiB, from `/proc/self/status` (`None` elsewhere).
fn rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// An endless stream of simulated frames: the paper's paths with seeds 0, 1, 2, ..., each run
/// shifted to start one second after the previous one ended.
fn frames(sensor: Sensor) -> impl Iterator<Item = Frame> {
    let mut offset_s = 4_294_967_000.0;
    (0u64..).flat_map(move |run| {
        let trajectory = if run % 2 == 0 {
            Trajectory::straight()
        } else {
            Trajectory::turn()
        };
        let scenario = Scenario {
            seed: run / 2,
            ..Scenario::preset(sensor, trajectory)
        };
        let start = offset_s;
        offset_s += scenario.duration_s + 1.0;
        let simulator = sim::Simulator::new(&scenario).expect("the preset scenarios simulate");
        (0..simulator.frame_count()).map(move |i| {
            let (mut frame, _) = simulator.frame(i);
            frame.stamp_s += start;
            frame
        })
    })
}

fn soak(sensor: Sensor, n: usize, seed: u64) -> Tally {
    let config = Config::preset(sensor);
    let robot = RobotModel::turtlebot4();
    let mut pipeline = Pipeline::new(&config, &robot).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut tally = Tally::default();
    let mut last_s = f64::NEG_INFINITY;
    let mut shift_s = 0.0;
    let mut live = BTreeSet::new();
    let mut ended = BTreeSet::new();
    let mut seen = BTreeSet::new();
    let mut rss_early = None;
    for (i, mut frame) in frames(sensor).take(n).enumerate() {
        if i == n / 5 {
            rss_early = rss_kib();
        }
        // The first frame sets up the detector: leave it whole.
        let r: f64 = if i == 0 { 1.0 } else { rng.random() };
        if r < 0.01 {
            frame.stamp_s = last_s;
        } else if r < 0.02 {
            frame.stamp_s = last_s - 0.5;
        } else if r < 0.025 {
            shift_s += rng.random_range(1.0..60.0);
        }
        if r >= 0.02 {
            frame.stamp_s += shift_s;
        }
        if (0.03..0.04).contains(&r) {
            frame.cloud = startrack::PointCloud::default();
        } else if (0.04..0.05).contains(&r) {
            frame.cloud.points.truncate(rng.random_range(0..20));
            frame.cloud.labels = None;
            frame.cloud.organized = None;
        }
        let out = match pipeline.step(&frame, &mut ()) {
            Ok(out) => out,
            Err(e) if frame.stamp_s < last_s => {
                assert!(e.to_string().contains("before"), "frame {i}: {e}");
                tally.refused += 1;
                continue;
            }
            Err(e) => panic!("frame {i} at {} s: {e}", frame.stamp_s),
        };
        last_s = frame.stamp_s;
        let candidates = &out.detection.candidates;
        tally.max_candidates = tally.max_candidates.max(candidates.len());
        for c in candidates {
            assert!(
                c.center_floor.iter().all(|v| v.is_finite())
                    && c.features.iter().all(|v| v.is_finite())
                    && !c.cost.is_nan(),
                "frame {i}: {c:?}"
            );
        }
        assert_eq!(out.associations.len(), candidates.len());
        assert!(out.contour.points.len() <= config.tracker.contour.max_points);
        let track = out.track.as_ref().expect("detect and track");
        if let Some(e) = &track.estimate {
            assert!(e.is_finite(), "frame {i}: {e:?}");
            let p = e.pos_cov();
            assert!(
                (p[(0, 1)] - p[(1, 0)]).abs() <= 1e-9 * p.norm() && p[(0, 0)] > 0.0,
                "frame {i}: {p}"
            );
            assert!(p.determinant() > 0.0, "frame {i}: {p}");
            assert!(track.heading_rad.is_some_and(f64::is_finite), "frame {i}");
            tally.tracked += 1;
        }
        let manager = pipeline.tracker().expect("detect and track");
        let now: BTreeSet<u64> = manager.tracks().iter().map(|t| t.id).collect();
        assert_eq!(now.len(), manager.tracks().len(), "frame {i}: an id twice");
        assert!(now.len() <= config.tracker.manager.max_tracks);
        tally.max_tracks = tally.max_tracks.max(now.len());
        assert!(
            now.is_disjoint(&ended),
            "frame {i}: an ended track's id came back: {:?}",
            now.intersection(&ended).collect::<Vec<_>>()
        );
        for id in out.associations.iter().flatten().chain(&out.track_id) {
            assert!(!ended.contains(id), "frame {i}: id {id} reused");
        }
        ended.extend(live.difference(&now).copied());
        seen.extend(now.iter().copied());
        live = now;
        tally.frames += 1;
    }
    tally.ids = seen.len();
    tally.rss_kib = rss_early.zip(rss_kib());
    assert!(tally.refused > 0, "some stamps went back");
    assert!(
        tally.tracked > tally.frames / 2,
        "the robot is tracked most of the time: {tally:?}"
    );
    assert!(
        tally.ids > 1,
        "runs back to back end tracks and start new ones"
    );
    eprintln!("{sensor}: {tally:?}");
    tally
}

#[test]
fn two_thousand_simulated_frames_through_detect_and_track() {
    soak(Sensor::Cube1, 2000, 1);
    soak(Sensor::D435i, 500, 2);
}

/// Memory: the resident size may not grow by more than 64 MiB from a fifth of the way to the end
/// (asserted here only, where the test runs alone; in the normal run other tests share the process).
///
/// Measured on the shared 2-core machine (release, `nice -n 19`, run alone): 206 s wall for both
/// sensors (Cube 1: 9 887 frames stepped, 113 stamps refused, 416 track ids, at most 3 live tracks,
/// resident 9.2 → 9.3 MB from a fifth of the way to the end; D435i: 9 889 stepped, 111 refused,
/// 247 ids, resident 23.8 → 23.9 MB).
#[test]
#[ignore = "long: 10^4 frames per sensor; run with --ignored"]
fn ten_thousand_simulated_frames_per_sensor_through_detect_and_track() {
    for (sensor, seed) in [(Sensor::Cube1, 3), (Sensor::D435i, 4)] {
        let tally = soak(sensor, 10_000, seed);
        if let Some((early, end)) = tally.rss_kib {
            assert!(
                end <= early + 64 * 1024,
                "{sensor}: resident memory grew from {early} KiB to {end} KiB"
            );
        }
    }
}
