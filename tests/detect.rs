//! The detector end to end on synthetic frames (paper Algorithm 1): a box robot among clutter, seen by
//! a D435i-like camera and a Cube-like LiDAR with each preset's geometry, and the URDF prior hookup.
//! "Found" means the box centre lies within 0.25 m of the true centre, horizontally in the floor frame.

#[path = "support/detect_scene.rs"]
pub(crate) mod scene;

use std::path::PathBuf;

use nalgebra::Vector3;
use scene::{D435I_848, Pose, Scene, Solid, camera_frame, lidar_frame, sampled_frame};
use startrack::{Config, Frame, Pipeline, Plane, PointCloud, RobotModel, Sensor};
use startrack::{DetectError, Detector, FrameDetection, PriorSource};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// The paper's robot box (f_p's edges) among clutter of other sizes and a wall.
fn cluttered_scene(robot_xy: [f64; 2], wall_x_m: f64) -> Scene {
    Scene {
        solids: vec![
            Solid::Box {
                center: robot_xy,
                yaw_rad: 0.6,
                size_m: [0.39, 0.33, 0.21],
            },
            // A cabinet, a crate, a post, a small parcel.
            Solid::Box {
                center: [1.9, -1.0],
                yaw_rad: 0.2,
                size_m: [0.8, 0.6, 0.9],
            },
            Solid::Box {
                center: [2.0, 0.9],
                yaw_rad: -0.3,
                size_m: [0.6, 0.5, 0.45],
            },
            Solid::Cylinder {
                center: [1.2, -0.35],
                radius_m: 0.05,
                height_m: 1.2,
            },
            // A pipe lying on the floor.
            Solid::Box {
                center: [1.1, 0.55],
                yaw_rad: 0.4,
                size_m: [0.6, 0.08, 0.08],
            },
            Solid::WallX { x_m: wall_x_m },
        ],
        robot: Some(0),
    }
}

/// The sampled surfaces of `scene` (7 mm on solids, 2 cm on floor and wall, 3 mm noise) in the
/// sensor frame of `pose`.
fn sampled(scene: &Scene, pose: &Pose, seed: u64) -> PointCloud {
    sampled_frame(
        scene,
        pose,
        [0.4, 4.0],
        [-3.0, 3.0],
        0.02,
        0.007,
        0.003,
        seed,
    )
}

fn assert_found(result: &FrameDetection, detector: &Detector, cloud: &PointCloud, truth: [f64; 2]) {
    let d = result
        .detection
        .as_ref()
        .unwrap_or_else(|| panic!("not detected: {:?}", result.candidates));
    let c = d.robot.center_floor;
    let off = (c.x - truth[0]).hypot(c.y - truth[1]);
    assert!(
        off <= 0.25,
        "centre {c} is {off} m from {truth:?}; {:?}",
        d.robot
    );
    // Cross-check the floor frame: the centre maps back to the sensor-frame box centre.
    assert!((detector.floor().to_sensor(&c) - d.robot.obb.center).norm() < 1e-9);
    // The cluster is the robot: its points carry the robot label.
    let labels = cloud.labels.as_ref().unwrap();
    let robot_points: std::collections::HashSet<[u32; 3]> = cloud
        .points
        .iter()
        .zip(labels)
        .filter(|(_, l)| **l == 1)
        .map(|(p, _)| p.map(f32::to_bits))
        .collect();
    let hits = d
        .points
        .iter()
        .filter(|p| robot_points.contains(&p.map(f32::to_bits)))
        .count();
    assert!(
        hits as f64 >= 0.95 * d.points.len() as f64,
        "{hits} of {}",
        d.points.len()
    );
    assert_eq!(d.points.len(), d.robot.points);
    // Candidates are sorted; the robot is the first, the others follow.
    assert!(result.candidates.windows(2).all(|w| w[0].cost <= w[1].cost));
    assert_eq!(result.candidates[0], d.robot);
    assert_eq!(&result.candidates[1..], &d.others[..]);
    assert!(d.robot.cost <= 1.0);
}

#[test]
fn camera_frame_with_clutter_finds_the_robot() {
    let config = Config::paper(Sensor::D435i);
    let scene = cluttered_scene([1.5, 0.2], 3.5);
    let pose = Pose::camera(0.5, 0.0);
    let cloud = sampled(&scene, &pose, 1);
    let mut detector = Detector::new(&config, &cloud).unwrap();
    // Floor at y = 0.5 in the optical frame; the normal points to the sensor (up = −y).
    let plane = detector.plane();
    assert!((plane.d - 0.5).abs() < 0.01, "{plane:?}");
    assert!(
        plane.normal.dot(&Vector3::new(0.0, -1.0, 0.0)) > 0.9999,
        "{plane:?}"
    );
    assert!((detector.floor().sensor_height_m - 0.5).abs() < 0.01);
    let result = detector.detect(&cloud);
    assert_found(&result, &detector, &cloud, [1.5, 0.2]);
    // The clutter inside the area is clustered too (cabinet, crate, post, pipe), none robot-like.
    assert!(result.candidates.len() >= 5, "{:?}", result.candidates);
    assert!(result.candidates[1].cost > 1.0);
    // The PCA box of the whole robot surface gives f_p.
    let f = result.candidates[0].features;
    for (a, b) in f.iter().zip(config.target.features.unwrap()) {
        assert!((a - b).abs() < 0.02, "{f:?}");
    }
    let s = result.stats;
    assert_eq!(s.input_points, cloud.len());
    assert!(
        s.after_crop < s.input_points && s.after_ground < s.after_crop,
        "{s:?}"
    );
    assert_eq!(s.clusters, result.candidates.len());
    // Reproducible frame to frame.
    assert_eq!(detector.detect(&cloud), result);
}

#[test]
fn camera_frame_robot_at_other_places() {
    let config = Config::paper(Sensor::D435i);
    for (k, xy) in [[1.3, 0.1], [2.1, 0.2], [1.0, -0.1], [2.05, -0.3]]
        .into_iter()
        .enumerate()
    {
        let scene = cluttered_scene(xy, 3.5);
        let cloud = sampled(&scene, &Pose::camera(0.5, 0.0), k as u64);
        let mut detector = Detector::new(&config, &cloud).unwrap();
        let result = detector.detect(&cloud);
        assert_found(&result, &detector, &cloud, xy);
    }
}

#[test]
fn camera_frame_without_robot_finds_nothing_robot_like() {
    let config = Config::paper(Sensor::D435i);
    let mut scene = cluttered_scene([1.5, 0.2], 3.5);
    scene.solids.remove(0);
    scene.robot = None;
    let cloud = sampled(&scene, &Pose::camera(0.5, 0.0), 2);
    let mut detector = Detector::new(&config, &cloud).unwrap();
    let result = detector.detect(&cloud);
    assert!(
        result.detection.is_none(),
        "{:?}",
        result.detection.map(|d| d.robot)
    );
    assert!(result.candidates.iter().all(|c| c.cost > 1.0));
}

/// The Cube 1 at 1 m (the preset's plane z = −1), pitched down 28° so the robot is in its ±15° field.
fn cube_scene(robot_xy: [f64; 2]) -> (Scene, Pose) {
    let mut scene = cluttered_scene(robot_xy, 3.5);
    // The Cube sees farther: move the cabinet into its view as well.
    scene.solids[1] = Solid::Box {
        center: [2.2, 0.9],
        yaw_rad: 0.2,
        size_m: [0.8, 0.6, 0.9],
    };
    (scene, Pose::cube(1.0, 28.0 * DEG))
}

#[test]
fn cube_sampled_frame_finds_the_robot() {
    let config = Config::paper(Sensor::Cube1);
    let robot_xy = [1.5, -0.2];
    let (scene, pose) = cube_scene(robot_xy);
    let cloud = sampled(&scene, &pose, 5);
    let mut detector = Detector::new(&config, &cloud).unwrap();
    assert!(
        (detector.plane().d - 1.0).abs() < 0.01,
        "{:?}",
        detector.plane()
    );
    let result = detector.detect(&cloud);
    assert_found(&result, &detector, &cloud, robot_xy);
}

/// A ray-cast Cube frame at the real scan density: 0.21° × 67 lines over ±36° × ±15° (4.4 Hz at the
/// measured 295 lines/s, docs/sensors.md), 5 mm range noise. At ~1.7 m range a surface facing the sensor
/// gets ~34 points within 3 cm, and the robot's inclined faces fewer, so the paper's m_c = [0.03, 30]
/// breaks the robot into fragments (no detection); eps 0.04 m keeps it whole.
#[test]
fn cube_frame_with_clutter_finds_the_robot() {
    let robot_xy = [1.5, -0.2];
    let (scene, pose) = cube_scene(robot_xy);
    let cloud = lidar_frame(
        &scene,
        &pose,
        36.0 * DEG,
        0.21 * DEG,
        15.0 * DEG,
        67,
        1.3,
        0.005,
        3,
    );
    assert!(
        cloud.len() > 15_000 && cloud.len() < 25_000,
        "{}",
        cloud.len()
    );
    let mut detector = Detector::new(&Config::paper(Sensor::Cube1), &cloud).unwrap();
    // The fitted floor is 1 m below the sensor and tilted by the pitch.
    let plane = detector.plane();
    assert!((plane.d - 1.0).abs() < 0.01, "{plane:?}");
    let up_sensor = pose.floor_from_sensor.transpose() * Vector3::z();
    assert!(plane.normal.dot(&up_sensor) > 0.9999, "{plane:?}");
    assert!(detector.detect(&cloud).detection.is_none());
    let mut config = Config::paper(Sensor::Cube1);
    config.cluster.eps_m = 0.04;
    let mut detector = Detector::new(&config, &cloud).unwrap();
    let result = detector.detect(&cloud);
    assert_found(&result, &detector, &cloud, robot_xy);
}

#[test]
fn empty_and_tiny_clouds() {
    let config = Config::paper(Sensor::D435i);
    assert!(matches!(
        Detector::new(&config, &PointCloud::default()),
        Err(DetectError::Ground(_))
    ));
    let plane = Plane::from_coefficients([0.0, 1.0, 0.0, -0.5]).unwrap();
    let mut detector = Detector::from_plane(&config, plane).unwrap();
    let r = detector.detect(&PointCloud::default());
    assert!(r.detection.is_none() && r.candidates.is_empty());
    assert_eq!(r.stats.input_points, 0);
    let r = detector.detect(&PointCloud::from_points(vec![[0.0, 0.0, 1.0]]));
    assert!(r.detection.is_none());
    assert_eq!(
        (r.stats.after_crop, r.stats.after_ground, r.stats.clusters),
        (1, 1, 0)
    );
    // A collinear first frame cannot give a plane.
    let line: Vec<[f32; 3]> = (0..200)
        .map(|i| [0.0, 0.5, 0.5 + i as f32 * 0.01])
        .collect();
    let e = Detector::new(&config, &PointCloud::from_points(line)).unwrap_err();
    assert!(e.to_string().contains("collinear"), "{e}");
    // A plane through the sensor has no floor frame.
    let through = Plane::from_coefficients([0.0, 1.0, 0.0, 0.0]).unwrap();
    assert!(matches!(
        Detector::from_plane(&config, through),
        Err(DetectError::FloorFrame { .. })
    ));
}

#[test]
fn a_detection_only_pipeline_fits_once_and_detects_each() {
    let config = Config::paper(Sensor::D435i);
    let scene = cluttered_scene([1.5, 0.2], 3.5);
    let pose = Pose::camera(0.5, 0.0);
    let mut pipeline = Pipeline::detect_only(&config);
    assert!(pipeline.detector().is_none());
    for s in 0..2 {
        let frame = Frame {
            stamp_s: s as f64,
            cloud: sampled(&scene, &pose, 10 + s),
        };
        let out = pipeline.step(&frame, &mut ()).unwrap();
        assert_eq!(out.index, s as usize);
        assert!(out.detection.detection.is_some() && out.robot.is_some());
        assert!(out.track.is_none() && out.contour.points.is_empty());
    }
    let plane = *pipeline.detector().unwrap().plane();
    // The plane was fitted once, on the first frame.
    let first = Detector::new(&config, &sampled(&scene, &pose, 10)).unwrap();
    assert_eq!(plane, *first.plane());
}

fn shipped_urdf() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/turtlebot4.urdf")
}

#[test]
fn urdf_prior_comes_from_the_box_edges() {
    let mut config = Config::paper(Sensor::D435i);
    config.target.urdf = Some(shipped_urdf());
    let plane = Plane::from_coefficients([0.0, 1.0, 0.0, -0.5]).unwrap();
    let detector = Detector::from_plane(&config, plane).unwrap();
    let prior = detector.prior();
    assert_eq!(prior.source, PriorSource::Urdf(shipped_urdf()));
    assert!(prior.meshes.is_empty());
    // TurtleBot 4 union: 0.342 × 0.342 footprint, z 0.005–0.349.
    let want = [0.344, 0.342, 0.342];
    for (f, w) in prior.features.iter().zip(want) {
        assert!((f - w).abs() < 1e-9, "{:?}", prior.features);
    }
    assert!((prior.features[4] - 0.344 * 0.342).abs() < 1e-9);
    assert_eq!(
        prior.features,
        startrack::internals::detect::features::prior_features(&RobotModel::turtlebot4())
    );
    // Without a URDF the configured features are used.
    let config = Config::paper(Sensor::D435i);
    let detector = Detector::from_plane(&config, plane).unwrap();
    assert_eq!(detector.prior().source, PriorSource::Config);
    assert_eq!(Some(detector.prior().features), config.target.features);
}

#[test]
fn urdf_with_only_meshes_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("meshy.urdf");
    std::fs::write(
        &path,
        r#"<robot name="m"><link name="base"><collision><geometry>
           <mesh filename="package://m/base.stl"/></geometry></collision></link></robot>"#,
    )
    .unwrap();
    let mut config = Config::paper(Sensor::Cube1);
    config.target.urdf = Some(path.clone());
    let plane = Plane::from_coefficients([0.0, 0.0, 1.0, 1.0]).unwrap();
    let e = Detector::from_plane(&config, plane).unwrap_err();
    assert!(matches!(e, DetectError::Robot(_)));
    let msg = e.to_string();
    assert!(
        msg.contains("meshy.urdf") && msg.contains("base.stl"),
        "{msg}"
    );
    // A URDF mixing primitives and meshes works and reports the meshes.
    std::fs::write(
        &path,
        r#"<robot name="m"><link name="base">
           <collision><geometry><box size="0.4 0.3 0.2"/></geometry></collision>
           <collision><geometry><mesh filename="package://m/arm.stl"/></geometry></collision>
           </link></robot>"#,
    )
    .unwrap();
    let d = Detector::from_plane(&config, plane).unwrap();
    assert_eq!(
        d.prior().meshes,
        vec!["base: package://m/arm.stl".to_string()]
    );
    assert!((d.prior().features[0] - 0.4).abs() < 1e-12);
}

#[test]
fn target_urdf_in_a_config_file_is_used() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("c.toml");
    let urdf = shipped_urdf();
    std::fs::write(
        &file,
        format!("[target]\nurdf = {:?}\n", urdf.display().to_string()),
    )
    .unwrap();
    let config = Config::load(Sensor::D435i, Some(&file)).unwrap();
    assert_eq!(config.target.urdf.as_deref(), Some(urdf.as_path()));
    // A TurtleBot-shaped robot (a cylinder r 0.17, h 0.35) is found with the URDF prior.
    let scene = Scene {
        solids: vec![
            Solid::Cylinder {
                center: [1.5, 0.1],
                radius_m: 0.17,
                height_m: 0.35,
            },
            Solid::Box {
                center: [1.9, -0.9],
                yaw_rad: 0.2,
                size_m: [0.8, 0.6, 0.9],
            },
        ],
        robot: Some(0),
    };
    let cloud = camera_frame(&scene, &Pose::camera(0.5, 0.0), &D435I_848, 0.01, 10.0, 4);
    let mut detector = Detector::new(&config, &cloud).unwrap();
    assert!(matches!(detector.prior().source, PriorSource::Urdf(_)));
    let result = detector.detect(&cloud);
    assert_found(&result, &detector, &cloud, [1.5, 0.1]);
}

/// PCL's stereo table scene (a table with a mug and clutter, no robot; `tests/data/README.md`):
/// nothing in it is the TurtleBot. Its most robot-like cluster (0.35 × 0.22 × 0.14 m) costs
/// J ≈ 1.17 against the URDF prior: above the paper's γ3 = 1.0 the preset uses, so neither the
/// library (with or without `target.views`) nor `startrack detect` reports a robot.
#[test]
fn the_pcl_table_scene_holds_no_robot() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/realdata/pcl/table_scene_mug_stereo_textured.pcd");
    let config = Config::preset(Sensor::D435i);
    let cloud = startrack::internals::io::pcd::read_pcd_file(&path)
        .unwrap()
        .cloud;
    // The preset, and the preset with the robot as the sensor sees it (`target.views`, whose first
    // version took a 0.35 × 0.22 × 0.14 m cluster here for the robot at J 0.995).
    for views in [false, true] {
        let mut config = config.clone();
        config.target.views = views;
        let mut detector = Detector::new(&config, &cloud).unwrap();
        let result = detector.detect(&cloud);
        assert!(
            result.detection.is_none(),
            "views {views}: {:?}",
            result.detection
        );
        assert!(
            result
                .candidates
                .iter()
                .all(|c| c.cut || c.cost > config.target.max_cost),
            "views {views}: {:?}",
            result.candidates
        );
    }
    let out = tempfile::tempdir().unwrap();
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_startrack"))
        .arg("detect")
        .arg(&path)
        .args(["--sensor", "d435i", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(status.status.success(), "{status:?}");
    let csv = std::fs::read_to_string(out.path().join("detections.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 1, "{csv}");
    assert!(rows[0].starts_with("0,0,false,"), "{csv}");
}
