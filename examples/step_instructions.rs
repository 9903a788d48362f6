//! Counts the instructions of the per-frame tracking step with one robot, single-track path versus
//! track manager, for `valgrind --tool=callgrind` (instruction counts repeat on a noisy machine;
//! wall time does not):
//!
//! ```sh
//! cargo build --release --example step_instructions
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/step_instructions tracker
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/step_instructions manager
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/step_instructions none
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/step_instructions manager noise
//! ```
//!
//! Each runs the same set-up and 2000 frames (a 0.17 m cylinder, 600 points, at 10 Hz); `none`
//! is the set-up alone, so (tracker − none) / 2000 and (manager − none) / 2000 are the per-frame
//! instructions. The input is the same as `cargo bench --bench track`'s `frame_one_robot_*`.

use rand::{RngExt, SeedableRng};
use startrack::RobotModel;
use startrack::TrackerConfig;
use startrack::internals::track::ContourExtractor;
use startrack::{FloorFrame, Plane};
use startrack::{Offer, TrackManager, Tracker};

const FRAMES: usize = 2000;

fn main() {
    let mode = std::env::args().nth(1).unwrap_or_else(|| "manager".into());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let (x, y): (f64, f64) = (2.0, 0.0);
    let towards = (-y).atan2(-x);
    let cluster: Vec<[f32; 3]> = (0..600)
        .map(|j| {
            let a = towards + std::f64::consts::PI * (j as f64 / 599.0 - 0.5);
            let mut g = || (rng.random::<f64>() - 0.5) * 0.02 * 3f64.sqrt();
            let (px, py) = (x + 0.17 * a.cos() + g(), y + 0.17 * a.sin() + g());
            let z = 0.02 + 0.06 * (j % 7) as f64 / 6.0;
            [(-py) as f32, px as f32, (z - 1.0) as f32]
        })
        .collect();
    let robot = RobotModel::turtlebot4();
    // `noise` as the second argument: the Cube preset's sensor noise model (per-point R).
    let config = if std::env::args().nth(2).as_deref() == Some("noise") {
        TrackerConfig {
            noise: startrack::Config::preset(startrack::Sensor::Cube1)
                .tracker
                .noise,
            ..TrackerConfig::default()
        }
    } else {
        TrackerConfig::default()
    };
    let extractor = ContourExtractor::new(&config, &robot);
    let plane = Plane::from_coefficients([0.0, 0.0, 1.0, 1.0]).expect("a plane");
    let floor = FloorFrame::new(&plane, &nalgebra::Vector3::y()).expect("a floor frame");
    let offer = [Offer {
        centre_m: [2.05, 0.0],
        cost: 0.2,
        points: &cluster,
        times: None,
        part: false,
    }];
    let mut tracker = Tracker::new(&config, &robot).expect("the default config");
    let mut manager = TrackManager::new(&config, &robot).expect("the default config");
    let mut tracked = 0;
    for k in 0..FRAMES {
        let stamp_s = k as f64 * 0.1;
        match mode.as_str() {
            "tracker" => {
                let prediction = tracker.predict(k, stamp_s).expect("stamps go forward");
                let gate = prediction.estimate().map(|e| (e, tracker.model()));
                let contour = extractor.extract(&cluster, None, &floor, gate);
                let out = tracker.update_points(prediction, Some(&contour.points));
                tracked += usize::from(out.status.has_track());
            }
            "manager" => {
                let out = manager
                    .step(k, stamp_s, &offer, &floor)
                    .expect("stamps go forward");
                tracked += usize::from(out.track.status.has_track());
            }
            _ => {}
        }
    }
    println!("{mode}: {tracked} of {FRAMES} frames tracked");
}
