//! Robots other than the TurtleBot 4: the detector's limits follow the robot description
//! (`target.urdf`): a 0.6 m tall robot (`assets/turtlebot4_payload.urdf`, the TurtleBot 4 with a
//! payload box) driving the demo paths with no other config change is not cut by the height cap more
//! than the TurtleBot, and is found as often: within a percentage point over both sensors and paths
//! (see the test for the frames where the two differ, and why).
//!
//! Each run is simulated in memory and scored against the simulator's truth
//! (`startrack::experiment::run_simulated`), the runs in parallel. Release mode: `cargo test --release
//! --test integration robots::`.

use std::path::PathBuf;

use rayon::prelude::*;
use startrack::Config;
use startrack::Plane;
use startrack::internals::detect::limits::{self, Limits};
use startrack::sim::{Scenario, Trajectory};
use startrack::{Detector, PriorSource};
use startrack::{RobotModel, Sensor};

fn tall_urdf() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/turtlebot4_payload.urdf")
}

/// The seeds the rates are summed over.
const SEEDS: [u64; 4] = [0, 1, 2, 3];
/// The D435i's frame rate in these runs: the same paths at a fifth of the demo's 30 Hz, so that the
/// test keeps to its time budget on 2 cores. The detector sees each frame on its own (the ground plane
/// is fitted on the first), so the detection rate per frame does not depend on the frame rate.
const D435I_RATE_HZ: f64 = 6.0;

/// Detected and visible frames (≥ 50 robot points), false detections, and frames where a candidate
/// on the robot was marked cut by the height cap, of one run.
#[derive(Debug, Clone, Copy, Default)]
struct Counts {
    detected: usize,
    visible: usize,
    false_detections: usize,
    cut: usize,
}

/// Runs the demo scenario for `sensor` × `trajectory` × `seed` with the robot `urdf` (None: the
/// shipped TurtleBot 4) and the preset whose only change is `target.urdf`.
fn run(sensor: Sensor, trajectory: &Trajectory, seed: u64, urdf: Option<&PathBuf>) -> Counts {
    let mut scenario = Scenario {
        seed,
        ..Scenario::preset(sensor, trajectory.clone())
    };
    scenario.stereo.rate_hz = D435I_RATE_HZ;
    let mut config = Config::preset(sensor);
    let robot = match urdf {
        Some(p) => {
            scenario.robot.urdf = Some(p.clone());
            config.target.urdf = Some(p.clone());
            RobotModel::from_urdf_file(p).unwrap()
        }
        None => RobotModel::turtlebot4(),
    };
    scenario.robot.name = robot.name.clone();
    let mut cut = 0;
    let m = startrack::experiment::run_simulated(&scenario, &config, &robot, |out, t| {
        cut +=
            usize::from(out.detection.candidates.iter().any(|c| {
                c.cut && (c.center_floor.x - t.x_m).hypot(c.center_floor.y - t.y_m) < 0.25
            }));
    })
    .expect("the scenario runs")
    .metrics;
    Counts {
        detected: m.detected_visible_frames.unwrap_or(0),
        visible: m.visible_frames,
        false_detections: m.false_detections.unwrap_or(0),
        cut,
    }
}

/// The tall robot on both sensors × both demo paths, over `SEEDS`: the height cap derived from its
/// URDF cuts it no more often than the TurtleBot 4's cuts the TurtleBot (with the old fixed
/// 0.38 / 0.40 m cap it was thrown away as a cut object), and it is found as often: over all four
/// runs its detection rate is within a percentage point of the TurtleBot's.
///
/// Measured (seeds 0–3, the D435i at 6 Hz; the rates are printed), TurtleBot 4 vs tall robot with
/// the presets: Cube straight 99.5 vs 98.4 %, turn 98.7 vs 100 %; D435i straight 99.6 vs 99.3 %,
/// turn 95.1 vs 93.2 %; over all 97.9 vs 97.4 %; no false detection. Where they differ:
/// - Cube `straight`, frame 0 or 1 of seeds 1–3: the chair-like object's leg and seat edge costs
///   J 0.7–1.0 against the tall robot (0.93 with its fill excess) and is offered beside the robot,
///   and before a track is confirmed two offers report neither (`startrack::Pipeline`).
/// - D435i `turn`, frames 51–52: the tall robot passes under the table's top, 0.12 m above its own;
///   the top lies in the band above the robot's height cap, so the robot is marked cut there. The
///   TurtleBot 4, 0.35 m lower, is not; it is cut at the start of the same path instead (frames 0–3,
///   under the chair's seat), where the tall robot, whose cap takes the seat in, is merged with the
///   chair.
///
/// Parts of the robot (`tracker.manager.parts`, `docs/tracker.md`) keep the track at the end of the
/// `straight` path, where the pillar hides the robot's far side: without them the Cube found the
/// tall robot in 94.8 % and the TurtleBot in 97.9 % of those frames. With views off the D435i finds
/// the tall robot in about 42 % of its frames: it sees a 0.60 × 0.34 × 0.24 m box of the
/// 0.60 × 0.34 × 0.34 m robot, and the variance term of the cost (weight 100) alone puts J at
/// about 1.0–1.3 > γ3 (`docs/presets.md`, "The robot as the sensor sees it").
#[test]
fn a_tall_robot_is_not_cut_by_the_height_cap() {
    let tall = tall_urdf();
    let cases: Vec<(Sensor, Trajectory, u64, bool)> = Sensor::ALL
        .iter()
        .flat_map(|&s| [(s, Trajectory::straight()), (s, Trajectory::turn())])
        .flat_map(|(s, t)| SEEDS.iter().map(move |&seed| (s, t.clone(), seed)))
        .flat_map(|(s, t, seed)| [(s, t.clone(), seed, false), (s, t, seed, true)])
        .collect();
    let counts: Vec<Counts> = cases
        .par_iter()
        .map(|(s, t, seed, is_tall)| run(*s, t, *seed, is_tall.then_some(&tall)))
        .collect();
    let (mut all_turtlebot, mut all_tall) = (Counts::default(), Counts::default());
    for sensor in Sensor::ALL {
        for trajectory in ["straight", "turn"] {
            let sum = |want_tall: bool| {
                let mut c = Counts::default();
                for ((s, t, _, is_tall), n) in cases.iter().zip(&counts) {
                    if *s == sensor && t.name == trajectory && *is_tall == want_tall {
                        c.detected += n.detected;
                        c.visible += n.visible;
                        c.false_detections += n.false_detections;
                        c.cut += n.cut;
                    }
                }
                c
            };
            let (turtlebot, tall) = (sum(false), sum(true));
            for (all, c) in [(&mut all_turtlebot, &turtlebot), (&mut all_tall, &tall)] {
                all.detected += c.detected;
                all.visible += c.visible;
            }
            eprintln!(
                "{sensor} {trajectory}: turtlebot4 {:.1} % ({}/{}, {} false), tall {:.1} % ({}/{}, {} false)",
                100.0 * rate(&turtlebot),
                turtlebot.detected,
                turtlebot.visible,
                turtlebot.false_detections,
                100.0 * rate(&tall),
                tall.detected,
                tall.visible,
                tall.false_detections
            );
            let what = format!("{sensor} {trajectory}: turtlebot4 {turtlebot:?}, tall {tall:?}");
            assert!(tall.visible >= 100, "{what}");
            // Both robots are cut where they touch the chair (its seat is just above the caps);
            // with the old fixed cap the tall robot was cut in every frame.
            assert!(tall.cut <= turtlebot.cut, "{what}");
            // The views let the tall robot be found: without them the D435i found it in 42 %.
            assert!(rate(&tall) >= 0.9, "{what}");
            assert_eq!(tall.false_detections, 0, "{what}");
        }
    }
    eprintln!(
        "all: turtlebot4 {:.1} % ({}/{}), tall {:.1} % ({}/{})",
        100.0 * rate(&all_turtlebot),
        all_turtlebot.detected,
        all_turtlebot.visible,
        100.0 * rate(&all_tall),
        all_tall.detected,
        all_tall.visible
    );
    assert!(
        rate(&all_tall) >= rate(&all_turtlebot) - 0.01,
        "turtlebot4 {all_turtlebot:?}, tall {all_tall:?}"
    );
}

/// Detected / visible frames.
fn rate(c: &Counts) -> f64 {
    c.detected as f64 / c.visible.max(1) as f64
}

/// The derived limits follow the robot: the tall robot's cap is above its 0.6 m top, its prior is its
/// own box, and the TurtleBot 4's cap stays below the tall robot's payload.
#[test]
fn limits_follow_the_urdf() {
    let plane = |s: Sensor| match s {
        Sensor::Cube1 => Plane::from_coefficients([0.0, 0.0, 1.0, 1.0]).unwrap(),
        Sensor::D435i => Plane::from_coefficients([0.0, 1.0, 0.0, -0.5]).unwrap(),
    };
    for sensor in Sensor::ALL {
        let mut config = Config::preset(sensor);
        let turtlebot = Detector::from_plane(&config, plane(sensor)).unwrap();
        assert_eq!(turtlebot.prior().source, PriorSource::Shipped);
        config.target.urdf = Some(tall_urdf());
        let tall = Detector::from_plane(&config, plane(sensor)).unwrap();
        let model = RobotModel::from_urdf_file(&tall_urdf()).unwrap();
        assert!((model.height_m() - 0.6).abs() < 1e-9);
        assert_eq!(*tall.limits(), Limits::derived(&config, &model));
        let (cap_tb, cap_tall) = (
            turtlebot.limits().max_height_m.unwrap(),
            tall.limits().max_height_m.unwrap(),
        );
        assert!(cap_tb > 0.349 && cap_tb < 0.45, "{:?}", turtlebot.limits());
        assert!(cap_tall > 0.6 && cap_tall < 0.7, "{:?}", tall.limits());
        assert!((tall.prior().features[0] - 0.595).abs() < 1e-9);
        eprintln!(
            "{sensor}: turtlebot4 {:?}, tall {:?}",
            turtlebot.limits(),
            tall.limits()
        );
    }
}

/// The noise figures the limits are derived from are the simulator's (and `docs/sensors.md`'s).
#[test]
fn noise_figures_match_the_simulator() {
    let lidar = startrack::sim::LidarModel::default();
    assert_eq!(lidar.range_sigma_m, limits::CUBE1_RANGE_SIGMA_M);
    let stereo = startrack::sim::StereoModel::default();
    assert_eq!(stereo.subpixel_px, limits::D435I_SUBPIXEL_PX);
    assert_eq!(stereo.fx_px, limits::D435I_FOCAL_PX);
    assert_eq!(stereo.baseline_m, limits::D435I_BASELINE_M);
}
