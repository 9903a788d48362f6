//! A person walking past the robot (`sim::with_person`, docs/simulator.md, "A walking person"):
//! both sensors see them, they are not the robot, and the detector must not report them as it.
//!
//! - The drawn walk keeps its promises: closest approach to robot 0 within 0.5–1.5 m, in view of the
//!   sensor for part of the run; the scenario round-trips through TOML.
//! - The person's points appear in the frames (unlabelled), where the person stands, and nowhere
//!   else does the frame change (the noise is keyed by ray, so the same seed without the person
//!   gives the same returns elsewhere).
//! - A short bank: random scenes with and without the person, both sensors (the D435i at a low
//!   rate to stay fast), detect + track + eval. The bars: no frame in which the detection or a
//!   track is on the person (`experiment::on_person_frames`), and the false detections the person
//!   adds (in frames without one when nobody walks) ≤ 1 % of the frames. The detection rates and
//!   the scenes' own false detections with and without the person are printed, not asserted: the
//!   person hides the robot now and then, which is the point, and the scenes' own false
//!   detections are the detector's (the bank's per-run bar, measured without a person).
//!
//! Release mode: `cargo test --release --test integration person::`.

use nalgebra::Point3;
use rayon::prelude::*;
use startrack::experiment::{on_person_frames, run_simulated};
use startrack::sim::{self, PERSON_APPROACH_M, Scenario, Simulator};
use startrack::{RobotModel, Sensor};

/// The D435i's rate in the bank runs: a sixth of its 30 Hz, to keep the test short.
const D435I_RATE_HZ: f64 = 5.0;

/// The random scene of `seed` for `sensor`, with a person, the D435i at [`D435I_RATE_HZ`].
fn scene_with_person(sensor: Sensor, seed: u64) -> (Scenario, Scenario, startrack::Config) {
    let mut scene = sim::random_scene(sensor, seed).unwrap();
    scene.scenario.stereo.rate_hz = D435I_RATE_HZ;
    let with = sim::with_person(scene.scenario.clone(), seed).unwrap();
    (scene.scenario, with, scene.config)
}

#[test]
fn drawn_walks_pass_the_robot_in_view_and_rerun_from_toml() {
    for sensor in Sensor::ALL {
        for seed in 0..4 {
            let (plain, with, _) = scene_with_person(sensor, seed);
            assert_eq!(with.people.len(), 1);
            assert!(!plain.to_toml().contains("people"));
            // Everything else is the scenario without the person.
            assert_eq!(
                Scenario {
                    people: vec![],
                    ..with.clone()
                },
                plain
            );
            let person = &with.people[0];
            let (d, t) = sim::person_approach(&with, person, 0).unwrap();
            assert!(
                (PERSON_APPROACH_M.0..=PERSON_APPROACH_M.1).contains(&d),
                "{sensor} seed {seed}: closest {d:.2} m at {t:.1} s"
            );
            assert!((1.6..=1.9).contains(&person.height_m));
            assert!((1.2..=1.4).contains(&person.speed_mps));
            let back =
                Scenario::from_toml(&with.to_toml(), std::path::Path::new("s.toml")).unwrap();
            assert_eq!(back, with);
            assert!(with.to_toml().contains("[[people]]"));
        }
    }
}

#[test]
fn the_person_shows_in_the_frames_where_they_stand() {
    for sensor in Sensor::ALL {
        let (plain, with, _) = scene_with_person(sensor, 1);
        let (a, b) = (
            Simulator::new(&plain).unwrap(),
            Simulator::new(&with).unwrap(),
        );
        let world_from_sensor = with.sensor.pose.world_from_sensor(sensor);
        let person = &with.people[0];
        let (mut frames_seen, mut most) = (0, 0);
        for i in 0..b.frame_count() {
            let (fa, ta) = a.frame_all(i);
            let (fb, tb) = b.frame_all(i);
            let stamp = b.stamp_s(i);
            // Points above the robots (0.5 m) within the person's reach of their centre.
            let near = |cloud: &startrack::PointCloud, c: [f64; 2]| {
                cloud
                    .points
                    .iter()
                    .zip(cloud.labels.as_ref().unwrap())
                    .filter(|(p, _)| p[0].is_finite())
                    .filter(|(p, l)| {
                        let q =
                            world_from_sensor * Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                        **l == 0 && q.z > 0.5 && (q.x - c[0]).hypot(q.y - c[1]) < 0.45
                    })
                    .count()
            };
            // The robots are only ever hidden by the person, never shown more.
            for (x, y) in ta.iter().zip(&tb) {
                assert!(y.visible_points <= x.visible_points, "{sensor} frame {i}");
            }
            if let Some(c) = person.centre_at(stamp) {
                let (na, nb) = (near(&fa.cloud, c), near(&fb.cloud, c));
                if nb > na + 20 {
                    frames_seen += 1;
                    most = most.max(nb - na);
                }
            }
            if person.swept_bounds(stamp - 0.2, stamp + 0.2).is_none() {
                // Not in the room during the scan: the frame is the one without the person.
                assert_eq!(fa.cloud.points, fb.cloud.points, "{sensor} frame {i}");
                assert_eq!(ta, tb);
            }
        }
        println!("{sensor}: the person adds points in {frames_seen} frames, at most {most}");
        assert!(
            frames_seen >= 5,
            "{sensor}: person seen in {frames_seen} frames"
        );
        assert!(most >= 100, "{sensor}: at most {most} person points");
    }
}

/// One bank run's figures: (frames, visible frames, detected visible frames, false detections,
/// frames on the person, frames with the person in the room), and the frames of the false
/// detections (a detection farther than eval's gate from the robot).
fn figures(scenario: &Scenario, config: &startrack::Config) -> ([usize; 6], Vec<usize>) {
    let robot = RobotModel::turtlebot4();
    let run = run_simulated(scenario, config, &robot, |_, _| {}).unwrap();
    let m = &run.metrics;
    let mut person_frames: Vec<usize> = run.people.iter().map(|p| p.frame).collect();
    person_frames.dedup();
    let gate_m = startrack::eval::EvalOptions::default().gate_m;
    let false_frames: Vec<usize> = run
        .detections
        .iter()
        .filter(|d| d.detected)
        .filter(|d| {
            let t = run.truth.iter().find(|t| t.frame == d.frame).unwrap();
            d.x_m
                .zip(d.y_m)
                .is_none_or(|(x, y)| (x - t.x_m).hypot(y - t.y_m) > gate_m)
        })
        .map(|d| d.frame)
        .collect();
    assert_eq!(false_frames.len(), m.false_detections.unwrap());
    (
        [
            m.frames,
            m.visible_frames,
            m.detected_visible_frames.unwrap(),
            m.false_detections.unwrap(),
            on_person_frames(&run).len(),
            person_frames.len(),
        ],
        false_frames,
    )
}

#[test]
fn a_short_bank_with_a_person_reports_no_frame_on_them() {
    let jobs: Vec<(Sensor, u64, bool)> = [Sensor::D435i, Sensor::Cube1]
        .into_iter()
        .flat_map(|s| (0..3).flat_map(move |seed| [(s, seed, true), (s, seed, false)]))
        .collect();
    type Figures = ([usize; 6], Vec<usize>);
    let results: Vec<(Sensor, u64, bool, Figures)> = jobs
        .par_iter()
        .map(|&(sensor, seed, person)| {
            let (plain, with, config) = scene_with_person(sensor, seed);
            let scenario = if person { with } else { plain };
            (sensor, seed, person, figures(&scenario, &config))
        })
        .collect();
    let get = |sensor: Sensor, person: bool| -> Vec<&(Sensor, u64, bool, Figures)> {
        results
            .iter()
            .filter(|r| r.0 == sensor && r.2 == person)
            .collect()
    };
    let mut failures = Vec::new();
    for sensor in Sensor::ALL {
        for person in [false, true] {
            let mine = get(sensor, person);
            let sum = |k: usize| mine.iter().map(|r| r.3.0[k]).sum::<usize>();
            let (frames, visible, detected, false_det) = (sum(0), sum(1), sum(2), sum(3));
            println!(
                "{sensor} {}: detection {detected}/{visible} = {:.1} %, false {false_det} of {frames} frames ({:.1} %); on the person {} frames (person in {} frames)",
                if person { "with a person" } else { "no person" },
                100.0 * detected as f64 / visible.max(1) as f64,
                100.0 * false_det as f64 / frames.max(1) as f64,
                sum(4),
                sum(5)
            );
            for r in &mine {
                println!("  seed {}: {:?}, false in frames {:?}", r.1, r.3.0, r.3.1);
            }
            if !person {
                continue;
            }
            assert!(sum(5) > 0, "{sensor}: the person is never in the room");
            if sum(4) > 0 {
                failures.push(format!("{sensor}: {} frames on the person", sum(4)));
            }
            // The false detections the person causes: those in frames that have none without the
            // person (the scenes' own are the detector's, measured by the bank without a person).
            let added: usize = mine
                .iter()
                .map(|r| {
                    let plain = get(sensor, false).into_iter().find(|p| p.1 == r.1).unwrap();
                    r.3.1.iter().filter(|f| !plain.3.1.contains(f)).count()
                })
                .sum();
            println!("  false detections the person adds: {added}");
            if 100 * added > frames {
                failures.push(format!(
                    "{sensor}: the person adds {added} false detections in {frames} frames"
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// The person cast per frame gives the points of a full cast of the scene with the person's parts
/// in it, labelled 0, and hides the robot behind them: the camera with the person posed at the
/// frame's time, the LiDAR with a person walking so slowly that they stand still during the scan.
#[test]
fn the_person_is_cast_as_a_full_cast_of_scene_and_person_does() {
    use startrack::internals::raycast::Primitive;
    use startrack::internals::sim::lidar::LidarSim;
    use startrack::internals::sim::noise::NoiseKey;
    use startrack::internals::sim::robot::RobotShape;
    use startrack::internals::sim::stereo::StereoSim;
    use startrack::sim::{Person, Trajectory};
    let shape = RobotShape::new(&RobotModel::turtlebot4());
    let key = NoiseKey { seed: 9 };
    let count = |cloud: &startrack::PointCloud, label: u8| {
        cloud
            .labels
            .as_ref()
            .unwrap()
            .iter()
            .filter(|&&l| l == label)
            .count()
    };
    // Walking across the line of sight between the sensor and the robot, at `at` at t = 0 after
    // two steps, the legs side by side there (a step later they straddle the line of sight).
    let walker = |at: [f64; 2], speed_mps: f64| Person {
        from_m: [at[0], at[1] - 1.4],
        to_m: [at[0], at[1] + 1.0],
        start_s: -1.4 / speed_mps,
        speed_mps,
        step_m: 0.7,
        height_m: 1.75,
        leg_length_m: 0.84,
        leg_radius_m: 0.065,
        torso_m: [0.35, 0.22, 0.58],
        head_radius_m: 0.1,
    };
    let cam = Scenario::preset(Sensor::D435i, Trajectory::straight());
    let world_from_cam = cam.sensor.pose.world_from_sensor(Sensor::D435i);
    let scene = cam.scene.primitives();
    let robot = shape.pose(&cam.trajectory.state_at(0.0).pose);
    let r = cam.trajectory.state_at(0.0).pose;
    let between = |sensor: [f64; 2], f: f64| {
        [
            sensor[0] + f * (r.x_m - sensor[0]),
            sensor[1] + f * (r.y_m - sensor[1]),
        ]
    };
    let person = walker(between(cam.sensor.pose.position_m, 0.6), 1.3);
    let fast = StereoSim::new(cam.stereo.clone(), world_from_cam, &scene);
    let alone = fast.frame(3, std::slice::from_ref(&robot), &[], &key);
    for t in [0.0, 0.27, 0.5] {
        let posed = person.posed(t).unwrap();
        let mut all = scene.clone();
        all.extend_from_slice(&posed.primitives);
        let brute = StereoSim::new(cam.stereo.clone(), world_from_cam, &all);
        let a = fast.frame(
            3,
            std::slice::from_ref(&robot),
            std::slice::from_ref(&posed),
            &key,
        );
        let b = brute.frame(3, std::slice::from_ref(&robot), &[], &key);
        assert_eq!(a.points, b.points, "t {t}");
        assert_eq!(a.labels, b.labels, "t {t}");
        if t == 0.0 {
            // In the line of sight: the person hides part of the robot.
            assert!(
                count(&a, 1) < count(&alone, 1),
                "{} of {}",
                count(&a, 1),
                count(&alone, 1)
            );
        }
    }

    let cube = Scenario::preset(Sensor::Cube1, Trajectory::straight());
    let world_from_cube = cube.sensor.pose.world_from_sensor(Sensor::Cube1);
    let scene = cube.scene.primitives();
    let r = cube.trajectory.state_at(0.0).pose;
    let sensor = cube.sensor.pose.position_m;
    let at = [
        sensor[0] + 0.75 * (r.x_m - sensor[0]),
        sensor[1] + 0.75 * (r.y_m - sensor[1]),
    ];
    // 1 nm/s: the person moves 0.2 nm during the 0.23 s scan.
    let still = walker(at, 1e-9);
    let mut parts: Vec<Primitive> = Vec::new();
    assert!(still.parts_into(0.1, &mut parts));
    let mut all = scene.clone();
    all.extend_from_slice(&parts);
    let lidar = |prims: &[Primitive]| LidarSim::new(cube.lidar.clone(), world_from_cube, prims);
    let robots = [&cube.trajectory];
    let a = lidar(&scene).frame(1, 0.0, &shape, &robots, std::slice::from_ref(&still), &key);
    let b = lidar(&all).frame(1, 0.0, &shape, &robots, &[], &key);
    // The same returns, to the 1e-10 m the person moves during the scan (a coordinate may round to
    // the next f32).
    assert_eq!(a.points.len(), b.points.len());
    for (p, q) in a.points.iter().zip(&b.points) {
        assert!((0..3).all(|k| (p[k] - q[k]).abs() <= 1e-6), "{p:?} {q:?}");
    }
    assert_eq!(a.labels, b.labels);
    let alone = lidar(&scene).frame(1, 0.0, &shape, &robots, &[], &key);
    assert!(
        count(&a, 1) < count(&alone, 1),
        "{} of {}",
        count(&a, 1),
        count(&alone, 1)
    );
}

/// Through the binary: `simulate --person` writes person.csv and a scenario.toml that reruns to the
/// same frames and person.csv; `bench-scenes --person` puts the person column in the table and the
/// counts in summary.json.
#[test]
fn simulate_and_bench_scenes_take_a_person() {
    use crate::cli::ok;
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let out = ok(&[
        "simulate",
        "--sensor",
        "cube1",
        "--trajectory",
        "straight",
        "--duration-s",
        "4",
        "--seed",
        "2",
        "--person",
        "--out",
        a.to_str().unwrap(),
    ]);
    assert!(
        out.contains("person 0:") && out.contains("closest to robot 0"),
        "{out}"
    );
    let scenario = a.join("scenario.toml");
    ok(&[
        "simulate",
        "--scenario",
        scenario.to_str().unwrap(),
        "--out",
        b.to_str().unwrap(),
    ]);
    let people = std::fs::read_to_string(a.join("person.csv")).unwrap();
    assert!(people.starts_with("frame,stamp_s,person_id,x_m,y_m,heading_rad\n"));
    assert!(people.lines().count() > 3, "{people}");
    for f in [
        "person.csv",
        "truth.csv",
        "frames/000005.pcd",
        "scenario.toml",
    ] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
    // The truth is the robot's alone: one row per frame.
    let truth = startrack::runfiles::read_truth(&a.join("truth.csv")).unwrap();
    assert!(
        truth
            .iter()
            .enumerate()
            .all(|(i, t)| t.frame == i && t.robot_id == 0)
    );

    let bank = dir.path().join("bank");
    let table = ok(&[
        "bench-scenes",
        "--scenes",
        "1",
        "--seed",
        "1",
        "--sensor",
        "cube1",
        "--person",
        "--out",
        bank.to_str().unwrap(),
    ]);
    assert!(table.contains("person frames (on person)"), "{table}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(bank.join("summary.json")).unwrap()).unwrap();
    let run = &summary["runs"][0];
    assert!(run["person_frames"].as_u64().unwrap() > 0, "{run}");
    assert_eq!(run["on_person_frames"], 0, "{run}");
    let scene = std::fs::read_to_string(bank.join("cube1_1").join("scenario.toml")).unwrap();
    assert!(scene.contains("[[people]]"));
}
