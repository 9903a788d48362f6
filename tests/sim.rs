//! The simulator end to end: point counts, noise statistics, field of view, labels against truth,
//! visibility along the preset runs, determinism (by seed, across thread counts, through the CLI).

use std::path::Path;

use nalgebra::Vector3;
use rayon::prelude::*;
use startrack::Sensor;
use startrack::internals::io::pcd::write_binary;
use startrack::runfiles::TruthRow;
use startrack::sim::{Object, Room, Scenario, Scene, SensorPose, Simulator, Trajectory};

fn preset(sensor: Sensor, trajectory: &str) -> Scenario {
    Scenario::preset(sensor, Trajectory::preset(trajectory).unwrap())
}

#[test]
fn cube_frame_has_the_measured_pulse_count_dropout_and_eye_shape() {
    let sim = Simulator::new(&preset(Sensor::Cube1, "straight")).unwrap();
    let (frame, truth) = sim.frame(3);
    let pulses = 67 * 343;
    let returns = frame.cloud.len();
    // Every pulse of the pitched-down Cube meets the floor or a wall beyond 1.5 m, so the only
    // losses are the 5 % dropout.
    let lost = 1.0 - returns as f64 / pulses as f64;
    assert!(
        (0.04..0.06).contains(&lost),
        "{returns} of {pulses}: {lost}"
    );
    // Stamped at the middle of the 67-line scan.
    assert!((frame.stamp_s - (3.0 / 4.4 + 67.0 / 295.0 / 2.0)).abs() < 1e-12);
    assert_eq!(truth.frame, 3);
    // Eye: max |elevation| narrower beyond |az| = 30° than at the centre.
    let max_el = |lo: f64, hi: f64| {
        frame
            .cloud
            .points
            .iter()
            .filter(|p| {
                let az = (p[0] as f64).atan2(p[1] as f64).to_degrees().abs();
                az >= lo && az < hi
            })
            .map(|p| {
                let r = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64).norm();
                (p[2] as f64 / r).asin().to_degrees().abs()
            })
            .fold(0.0, f64::max)
    };
    let (centre, edge) = (max_el(0.0, 3.0), max_el(30.0, 40.0));
    assert!(centre > 14.0 && centre < 15.2, "{centre}");
    assert!(edge < centre - 3.0, "centre {centre}, edge {edge}");
    // Nothing beyond the 72° field.
    assert!(max_el(36.2, 180.0) == 0.0);
}

/// A scene with one wall across the view at world x = `x_m`, the side walls far away.
fn wall_scene(x_m: f64) -> Scene {
    Scene {
        room: Room {
            min_m: [-1.0, -30.0],
            max_m: [x_m, 30.0],
            wall_height_m: 5.0,
        },
        objects: vec![],
    }
}

#[test]
fn cube_range_noise_is_gaussian_with_sigma_1_5_cm() {
    let mut s = preset(Sensor::Cube1, "straight");
    s.scene = wall_scene(2.0);
    s.sensor.pose = SensorPose {
        position_m: [0.0, 0.0],
        height_m: 1.0,
        yaw_deg: 0.0,
        pitch_down_deg: 0.0,
    };
    // Keep the robot out of the way.
    s.trajectory.start_m = [-0.5, -25.0];
    let sim = Simulator::new(&s).unwrap();
    let (frame, _) = sim.frame(0);
    // Level Cube at 1 m: wall at sensor y = 2, floor at sensor z = −1; the true range along each
    // point's own direction is the nearer of the two.
    let residuals: Vec<f64> = frame
        .cloud
        .points
        .iter()
        .map(|p| {
            let q = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            let r = q.norm();
            let d = q / r;
            let to_wall = 2.0 / d.y;
            let to_floor = if d.z < 0.0 { -1.0 / d.z } else { f64::INFINITY };
            r - to_wall.min(to_floor)
        })
        .collect();
    let n = residuals.len() as f64;
    assert!(n > 20_000.0);
    let mean = residuals.iter().sum::<f64>() / n;
    let var = residuals.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n;
    let kurt = residuals.iter().map(|e| (e - mean).powi(4)).sum::<f64>() / n / (var * var);
    assert!(mean.abs() < 0.001, "{mean}");
    assert!((var.sqrt() - 0.015).abs() < 0.0008, "{}", var.sqrt());
    assert!((kurt - 3.0).abs() < 0.2, "{kurt}");
}

#[test]
fn d435i_wall_at_2_m_has_the_formula_noise() {
    let mut s = preset(Sensor::D435i, "straight");
    s.scene = wall_scene(2.0);
    s.sensor.pose.position_m = [0.0, 0.0];
    s.sensor.pose.height_m = 5.0;
    s.scene.room.wall_height_m = 10.0;
    s.trajectory.start_m = [-0.5, -25.0];
    s.stereo.flying_probability = 0.0;
    let sim = Simulator::new(&s).unwrap();
    let (frame, _) = sim.frame(0);
    // The camera is level at 5 m, the wall 2 m ahead fills the image (±29.5° vertical < 5 m).
    let z: Vec<f64> = frame.cloud.points.iter().map(|p| p[2] as f64).collect();
    let n = z.len() as f64;
    assert!(n > 0.9 * 848.0 * 480.0 * 0.95, "{n}");
    let rms = (z.iter().map(|z| (z - 2.0).powi(2)).sum::<f64>() / n).sqrt();
    let formula = 2.0f64.powi(2) * 0.08 / (425.0 * 0.05);
    assert!((rms / formula - 1.0).abs() < 0.2, "{rms} vs {formula}");
    // Quantised to 1 mm.
    assert!(
        z.iter()
            .all(|z| ((z * 1000.0) - (z * 1000.0).round()).abs() < 1e-3)
    );
}

/// Robot points in the floor frame.
fn robot_points_floor(sim: &Simulator, frame: &startrack::Frame) -> Vec<Vector3<f64>> {
    let labels = frame.cloud.labels.as_ref().unwrap();
    frame
        .cloud
        .points
        .iter()
        .zip(labels)
        .filter(|(_, l)| **l == 1)
        .map(|(p, _)| {
            sim.floor_frame()
                .to_floor(&Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64))
        })
        .collect()
}

#[test]
fn labelled_robot_points_lie_on_the_true_footprint() {
    for sensor in Sensor::ALL {
        for traj in ["straight", "turn"] {
            let sim = Simulator::new(&preset(sensor, traj)).unwrap();
            let n = sim.frame_count();
            for i in (0..n).step_by((n / 8).max(1)) {
                let (frame, truth) = sim.frame(i);
                let pts = robot_points_floor(&sim, &frame);
                assert_eq!(pts.len(), truth.visible_points);
                assert!(pts.len() >= 50, "{sensor} {traj} frame {i}: {}", pts.len());
                // Footprint radius 0.171 plus noise: D435i 3σ at 2.7 m ≈ 0.08; the Cube 3σ 0.045
                // plus the smear of half a scan (0.2 m/s × 0.114 s).
                let margin = match sensor {
                    Sensor::D435i => 0.09,
                    Sensor::Cube1 => 0.07,
                };
                for p in &pts {
                    let d = (p.x - truth.x_m).hypot(p.y - truth.y_m);
                    assert!(d < 0.171 + margin, "{sensor} {traj} frame {i}: {d}");
                    assert!(p.z > -margin && p.z < 0.349 + margin, "{}", p.z);
                }
                // The visible side faces the sensor: the points' mean lies between the centre and
                // the sensor, within the footprint.
                let mean = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
                let off = (mean.x - truth.x_m).hypot(mean.y - truth.y_m);
                assert!(off < 0.171, "{sensor} {traj} frame {i}: mean off by {off}");
            }
        }
    }
}

fn frame_bytes(sim: &Simulator, i: usize) -> Vec<u8> {
    let mut buf = Vec::new();
    write_binary(&mut buf, &sim.frame(i).0.cloud).unwrap();
    buf
}

#[test]
fn output_is_identical_by_seed_and_across_thread_counts() {
    for sensor in Sensor::ALL {
        let s = Scenario {
            seed: 11,
            duration_s: 1.0,
            ..preset(sensor, "turn")
        };
        let run_with = |threads: usize| -> Vec<Vec<u8>> {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let sim = Simulator::new(&s).unwrap();
                (0..sim.frame_count().min(6))
                    .into_par_iter()
                    .map(|i| frame_bytes(&sim, i))
                    .collect()
            })
        };
        let one = run_with(1);
        assert_eq!(one, run_with(2), "{sensor}");
        assert_eq!(one, run_with(1), "{sensor}");
        let other_seed = Simulator::new(&Scenario {
            seed: 12,
            ..s.clone()
        })
        .unwrap();
        assert_ne!(one[0], frame_bytes(&other_seed, 0), "{sensor}");
    }
}

/// Visible robot points per frame for a preset run.
fn visibility(sensor: Sensor, traj: &str) -> Vec<TruthRow> {
    let s = preset(sensor, traj);
    startrack::sim::run(&s).unwrap().map(|(_, t)| t).collect()
}

#[test]
fn the_robot_stays_visible_along_both_preset_runs() {
    for sensor in Sensor::ALL {
        for traj in ["straight", "turn"] {
            let rows = visibility(sensor, traj);
            let mut counts: Vec<usize> = rows.iter().map(|r| r.visible_points).collect();
            counts.sort_unstable();
            let over_50 = counts.iter().filter(|&&c| c >= 50).count();
            println!(
                "{sensor} {traj}: {} frames, {over_50} with >= 50 robot points; robot points min {} median {} max {}",
                rows.len(),
                counts[0],
                counts[counts.len() / 2],
                counts[counts.len() - 1]
            );
            assert_eq!(over_50, rows.len(), "{sensor} {traj}");
            // Truth: speed ≤ 0.3 m/s, the trajectory's duration covered.
            assert!(rows.iter().all(|r| r.vx_mps.hypot(r.vy_mps) <= 0.3 + 1e-9));
            let last = rows.last().unwrap();
            let duration = Trajectory::preset(traj).unwrap().duration_s();
            assert!(last.stamp_s <= duration + 1e-9 && last.stamp_s > duration - 0.25);
        }
    }
}

/// The robot's outline (its 0.171 m body cylinder, bottom and top of the whole robot) at time `t`.
fn robot_outline_world(traj: &Trajectory, t: f64, z_low_m: f64) -> Vec<Vector3<f64>> {
    let p = traj.state_at(t).pose;
    let mut out = Vec::new();
    for k in 0..32 {
        let a = std::f64::consts::TAU * k as f64 / 32.0;
        for z in [z_low_m, 0.349] {
            out.push(Vector3::new(
                p.x_m + 0.171 * a.cos(),
                p.y_m + 0.171 * a.sin(),
                z,
            ));
        }
    }
    out
}

#[test]
fn the_robot_is_inside_both_fields_of_view_all_along() {
    for traj in ["straight", "turn"] {
        let trajectory = Trajectory::preset(traj).unwrap();
        // D435i: every outline point projects into the image, right of the invalid band, and lies
        // 0.9 … 2.7 m deep.
        let cam = preset(Sensor::D435i, traj);
        let sensor_from_world = cam.sensor.pose.world_from_sensor(Sensor::D435i).inverse();
        let m = &cam.stereo;
        let cube = preset(Sensor::Cube1, traj);
        let cube_from_world = cube.sensor.pose.world_from_sensor(Sensor::Cube1).inverse();
        let mut t = 0.0;
        while t <= trajectory.duration_s() {
            for q in robot_outline_world(&trajectory, t, 0.005) {
                let p = sensor_from_world * nalgebra::Point3::from(q);
                let (u, v) = (m.cx_px + m.fx_px * p.x / p.z, m.cy_px + m.fy_px * p.y / p.z);
                let band = m.fx_px * m.baseline_m / p.z;
                assert!(p.z > 0.9 && p.z < 2.7, "{traj} t {t}: depth {}", p.z);
                assert!(u > band && u < m.width_px as f64 && v > 0.0 && v < m.height_px as f64);
            }
            // Cube: the lowest 4 cm of the bumper's near edge are below the eye for the first 0.6 s
            // of `turn` (az ≈ 28°, where the envelope is 12°); the rest stays inside all along.
            for q in robot_outline_world(&trajectory, t, 0.05) {
                // Cube: inside the eye envelope and beyond the 1.5 m minimum range.
                let c = cube_from_world * nalgebra::Point3::from(q);
                let r = c.coords.norm();
                let az = c.x.atan2(c.y).to_degrees();
                let el = (c.z / r).asin().to_degrees();
                assert!(r > 1.5, "{traj} t {t}: range {r}");
                assert!(az.abs() < 36.0, "{traj} t {t}: az {az}");
                assert!(
                    el.abs() < cube.lidar.max_elevation_at_deg(az),
                    "{traj} t {t}: az {az} el {el}"
                );
            }
            t += 0.1;
        }
    }
}

#[test]
fn the_truth_frame_matches_the_world_layout() {
    // D435i at (0, −0.2), facing +x: the straight run's start (2.0, −1.0) is 2 m ahead, 0.8 m right.
    let sim = Simulator::new(&preset(Sensor::D435i, "straight")).unwrap();
    let t = sim.frame(0).1;
    assert!(
        (t.x_m - 2.0).abs() < 1e-9 && (t.y_m + 0.8).abs() < 1e-9,
        "{t:?}"
    );
    assert!((t.heading_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    assert!(t.vx_mps.abs() < 1e-9 && (t.vy_mps - 0.2).abs() < 1e-9);
    // The Cube at (0, 0.2): 1.2 m right.
    let sim = Simulator::new(&preset(Sensor::Cube1, "straight")).unwrap();
    let t = sim.frame(0).1;
    let y_world = -1.0 + 0.2 * t.stamp_s;
    assert!((t.x_m - 2.0).abs() < 1e-9 && (t.y_m - (y_world - 0.2)).abs() < 1e-9);
}

#[test]
fn the_scene_file_format_is_loadable() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = Scene::default();
    scene.objects.push(Object::Sphere {
        centre_m: [3.0, 0.0, 0.5],
        radius_m: 0.2,
    });
    let p = dir.path().join("scene.toml");
    std::fs::write(&p, toml::to_string(&scene).unwrap()).unwrap();
    assert_eq!(Scene::load(&p).unwrap(), scene);
}

fn read_dir_bytes(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for sub in ["", "frames"] {
        let d = dir.join(sub);
        let mut names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_file())
            .collect();
        names.sort();
        for p in names {
            out.push((
                p.strip_prefix(dir).unwrap().display().to_string(),
                std::fs::read(&p).unwrap(),
            ));
        }
    }
    out
}

#[test]
fn cli_writes_byte_identical_runs_and_reruns_its_scenario() {
    let exe = env!("CARGO_BIN_EXE_startrack");
    let dir = tempfile::tempdir().unwrap();
    let run = |out: &Path, extra: &[&str]| {
        let status = std::process::Command::new(exe)
            .arg("simulate")
            .args(extra)
            .arg("--out")
            .arg(out)
            .status()
            .unwrap();
        assert!(status.success());
    };
    let args = [
        "--sensor",
        "d435i",
        "--trajectory",
        "turn",
        "--seed",
        "5",
        "--duration-s",
        "0.2",
        "--resolution",
        "640x480",
    ];
    let (a, b, c) = (
        dir.path().join("a"),
        dir.path().join("b"),
        dir.path().join("c"),
    );
    run(&a, &args);
    run(&b, &args);
    let files = read_dir_bytes(&a);
    assert_eq!(files, read_dir_bytes(&b));
    let names: Vec<&str> = files.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "scenario.toml",
            "timestamps.csv",
            "truth.csv",
            "frames/000000.pcd",
            "frames/000001.pcd",
            "frames/000002.pcd",
            "frames/000003.pcd",
            "frames/000004.pcd",
            "frames/000005.pcd",
            "frames/000006.pcd"
        ]
    );
    let ts = std::str::from_utf8(&files[1].1).unwrap();
    assert!(ts.starts_with("file,stamp_s\n000000.pcd,0.0\n000001.pcd,0.0333"));
    let pcd = &files[3].1;
    assert!(String::from_utf8_lossy(&pcd[..200]).contains("FIELDS x y z label"));
    // The saved scenario reruns to the same bytes.
    let scenario = a.join("scenario.toml");
    let loaded = Scenario::load(&scenario).unwrap();
    assert_eq!(loaded.seed, 5);
    assert_eq!(loaded.stereo.width_px, 640);
    run(&c, &["--scenario", scenario.to_str().unwrap()]);
    assert_eq!(files, read_dir_bytes(&c));
}

#[test]
fn d435i_organized_frame_has_real_valid_fraction_and_artefacts() {
    let mut s = preset(Sensor::D435i, "straight");
    s.stereo.organized = true;
    let sim = Simulator::new(&s).unwrap();
    let (frame, truth) = sim.frame(150);
    let c = &frame.cloud;
    assert_eq!(c.len(), 848 * 480);
    assert_eq!(c.organized, Some((848, 480)));
    let valid = c.points.iter().filter(|p| p[2].is_finite()).count();
    let frac = valid as f64 / c.len() as f64;
    // Default (unorganized) output holds the same valid points, in the same order.
    s.stereo.organized = false;
    let dense = Simulator::new(&s).unwrap().frame(150).0.cloud;
    let finite: Vec<[f32; 3]> = c
        .points
        .iter()
        .copied()
        .filter(|p| p[2].is_finite())
        .collect();
    assert_eq!(dense.points, finite);
    assert_eq!(dense.organized, None);
    // Left band: at 7 m (the far wall) B·f/z ≈ 3 px; nothing valid in column 0.
    assert!((0..480).all(|v| c.points[v * 848][2].is_nan()));
    // The robot casts a shadow: in the robot's rows, invalid pixels directly left of robot pixels.
    let labels = c.labels.as_ref().unwrap();
    let mut shadow = 0;
    for v in 0..480 {
        let row = v * 848;
        if let Some(first) = (0..848).find(|&u| labels[row + u] == 1)
            && first >= 3
            && c.points[row + first - 3..row + first]
                .iter()
                .any(|p| p[2].is_nan())
        {
            shadow += 1;
        }
    }
    println!(
        "d435i frame 150: valid {frac:.3}, robot points {}, rows with a shadow left of the robot {shadow}",
        truth.visible_points
    );
    assert!((0.8..0.97).contains(&frac), "{frac}");
    assert!(shadow > 30, "{shadow}");
}

#[test]
fn cube_pulses_see_the_robot_at_their_own_time() {
    // The robot points of the first half of a scan (firing order) against those of the second: at
    // 0.3 m/s the robot moves 6.8 cm during one 0.227 s scan, so the halves' centroids move apart
    // along the motion (+y world = −x in the Cube frame) by ≈ 0.3 · 0.113 s more than at 0.02 m/s.
    // Both runs put the robot at the same place at the frame's stamp.
    let shift = |speed: f64| {
        let mut s = preset(Sensor::Cube1, "straight");
        s.trajectory.speed_mps = speed;
        let sim = Simulator::new(&s).unwrap();
        let stamp = sim.stamp_s(5);
        s.trajectory.start_m = [2.0, 0.0 - speed * stamp];
        let sim = Simulator::new(&s).unwrap();
        let (frame, _) = sim.frame(5);
        let labels = frame.cloud.labels.as_ref().unwrap();
        let robot: Vec<f64> = frame
            .cloud
            .points
            .iter()
            .zip(labels)
            .filter(|(_, l)| **l == 1)
            .map(|(p, _)| p[0] as f64)
            .collect();
        let half = robot.len() / 2;
        let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
        mean(&robot[..half]) - mean(&robot[half..])
    };
    let (fast, slow) = (shift(0.3), shift(0.02));
    println!(
        "cube smear: first-half minus second-half x: {fast:.4} m at 0.3 m/s, {slow:.4} m at 0.02 m/s"
    );
    let smear = fast - slow;
    assert!((0.02..0.05).contains(&smear), "{smear}");
}

/// Two robots, one partly behind the other as the camera and the LiDAR see them: casting them per
/// frame gives the points of a full cast of the scene with both in it (each ray sees the nearest),
/// and each robot's points carry its own label until the simulator counts them.
#[test]
fn two_robots_hide_each_other_as_a_full_cast_does() {
    use startrack::internals::sim::noise::NoiseKey;
    use startrack::internals::sim::robot::{FloorPose, RobotShape};
    use startrack::internals::sim::stereo::StereoSim;
    use startrack::sim::Segment;
    let shape = RobotShape::new(&startrack::RobotModel::turtlebot4());
    let key = NoiseKey { seed: 5 };
    let cam = preset(Sensor::D435i, "straight");
    let world_from_cam = cam.sensor.pose.world_from_sensor(Sensor::D435i);
    let scene = cam.scene.primitives();
    // The camera is at (0, −0.2): robot 1 stands 0.6 m behind robot 0 and 0.15 m aside.
    let near = FloorPose {
        x_m: 1.4,
        y_m: -0.2,
        yaw_rad: 0.3,
    };
    let far = FloorPose {
        x_m: 2.0,
        y_m: -0.05,
        yaw_rad: -1.0,
    };
    let robots = [shape.pose(&near), shape.pose(&far)];
    let mut all = scene.clone();
    for r in &robots {
        all.extend_from_slice(&r.primitives);
    }
    let fast = StereoSim::new(cam.stereo.clone(), world_from_cam, &scene);
    let brute = StereoSim::new(cam.stereo.clone(), world_from_cam, &all);
    let a = fast.frame(4, &robots, &[], &key);
    let b = brute.frame(4, &[], &[], &key);
    assert_eq!(a.points, b.points);
    let count = |cloud: &startrack::PointCloud, label: u8| {
        cloud
            .labels
            .as_ref()
            .unwrap()
            .iter()
            .filter(|&&l| l == label)
            .count()
    };
    let (n0, n1) = (count(&a, 1), count(&a, 2));
    // Robot 1 is seen beside robot 0, fewer of its points than if it stood alone.
    let alone = count(&fast.frame(4, &robots[1..], &[], &key), 1);
    assert!(n0 > 1000 && n1 > 100 && n1 < alone, "{n0} {n1} {alone}");

    // The Cube: two robots standing still, the far one behind the near one as the LiDAR sees it.
    let mut cube = preset(Sensor::Cube1, "straight");
    let base = cube.trajectory.clone();
    let still = |x: f64, y: f64| Trajectory {
        start_m: [x, y],
        segments: vec![Segment::Straight { length_m: 0.0 }],
        ..base.clone()
    };
    cube.trajectory = still(2.0, 0.2);
    let other = still(2.6, 0.35);
    let world_from_cube = cube.sensor.pose.world_from_sensor(Sensor::Cube1);
    let mut all = scene.clone();
    for t in [&cube.trajectory, &other] {
        all.extend_from_slice(&shape.pose(&t.state_at(0.0).pose).primitives);
    }
    let lidar = |prims: &[startrack::internals::raycast::Primitive]| {
        startrack::internals::sim::lidar::LidarSim::new(cube.lidar.clone(), world_from_cube, prims)
    };
    let a = lidar(&scene).frame(1, 0.0, &shape, &[&cube.trajectory, &other], &[], &key);
    let b = lidar(&all).frame(1, 0.0, &shape, &[], &[], &key);
    assert_eq!(a.points, b.points);
    let (n0, n1) = (count(&a, 1), count(&a, 2));
    let alone = count(
        &lidar(&scene).frame(1, 0.0, &shape, &[&other], &[], &key),
        1,
    );
    assert!(n0 > 300 && n1 > 20 && n1 < alone, "{n0} {n1} {alone}");
}

#[test]
fn culled_robot_recast_equals_a_full_cast_of_scene_and_robot() {
    use startrack::internals::sim::noise::NoiseKey;
    use startrack::internals::sim::robot::RobotShape;
    use startrack::internals::sim::stereo::StereoSim;
    use startrack::sim::Segment;
    let shape = RobotShape::new(&startrack::RobotModel::turtlebot4());
    let key = NoiseKey { seed: 3 };
    // D435i: per-frame recast of the robot's pixel rectangle against casting every pixel at the
    // scene with the robot in it. Same pixels, same noise draws: identical points.
    let cam = preset(Sensor::D435i, "turn");
    let world_from_cam = cam.sensor.pose.world_from_sensor(Sensor::D435i);
    let scene = cam.scene.primitives();
    let fast = StereoSim::new(cam.stereo.clone(), world_from_cam, &scene);
    for t in [0.0, 5.0, 9.0, 13.0] {
        let robot = shape.pose(&cam.trajectory.state_at(t).pose);
        let mut all = scene.clone();
        all.extend_from_slice(&robot.primitives);
        let brute = StereoSim::new(cam.stereo.clone(), world_from_cam, &all);
        let a = fast.frame(7, std::slice::from_ref(&robot), &[], &key);
        let b = brute.frame(7, &[], &[], &key);
        assert_eq!(a.points, b.points, "t {t}");
        assert!(
            a.labels
                .as_ref()
                .unwrap()
                .iter()
                .filter(|&&l| l == 1)
                .count()
                > 1000
        );
    }
    // Cube: a robot standing still (zero-length path), so every pulse time sees the same pose.
    let mut cube = preset(Sensor::Cube1, "straight");
    cube.trajectory.segments = vec![Segment::Straight { length_m: 0.0 }];
    cube.trajectory.start_m = [2.2, 0.4];
    let world_from_cube = cube.sensor.pose.world_from_sensor(Sensor::Cube1);
    let fast = startrack::internals::sim::lidar::LidarSim::new(
        cube.lidar.clone(),
        world_from_cube,
        &scene,
    );
    let robot = shape.pose(&cube.trajectory.state_at(0.0).pose);
    let mut all = scene.clone();
    all.extend_from_slice(&robot.primitives);
    let brute =
        startrack::internals::sim::lidar::LidarSim::new(cube.lidar.clone(), world_from_cube, &all);
    let a = fast.frame(2, 0.0, &shape, &[&cube.trajectory], &[], &key);
    let b = brute.frame(2, 0.0, &shape, &[], &[], &key);
    assert_eq!(a.points, b.points);
    assert!(
        a.labels
            .as_ref()
            .unwrap()
            .iter()
            .filter(|&&l| l == 1)
            .count()
            > 300
    );
}
