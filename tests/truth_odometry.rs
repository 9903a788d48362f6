//! Odometry as ground truth end to end (docs/recordings.md, "Odometry as ground truth"): a simulated
//! Cube run is tracked by the binary, its truth is written as `nav_msgs/msg/Odometry` on `/odom` into
//! an MCAP with our writer, in a frame rotated by 30° and shifted by (1.5, −0.7) m and a clock 0.23 s
//! ahead; `startrack eval --truth BAG --truth-topic /odom` must find the offset, the transform and
//! the metrics against truth.csv; with a drift of 1 % of the distance travelled, `--align window`
//! must report it. Also the reader's errors: damaged files, missing topics, wrong types, CSVs.
//!
//! Release mode (`cargo test --release --test integration truth_odometry::`): two short simulated runs.

use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use startrack::io::poses::{self, PoseQuery};
use startrack::io::{McapRecorder, OdometryData, Recorder};
use startrack::sim::{Scenario, Simulator};

const YAW_DEG: f64 = 30.0;
const SHIFT_M: [f64; 2] = [1.5, -0.7];
const OFFSET_S: f64 = 0.23;
/// Odometry rate (the TurtleBot 4 publishes /odom at about this).
const ODOM_HZ: f64 = 50.0;

use crate::cli::{ok, startrack};

/// Simulates `trajectory` (a preset name or a TOML file) with the Cube and tracks it; gives the
/// simulation folder and the run folder.
fn simulate_and_track(dir: &Path, trajectory: &str) -> (PathBuf, PathBuf) {
    let sim = dir.join("sim");
    let run = dir.join("run");
    let (s, r) = (sim.to_str().unwrap(), run.to_str().unwrap());
    ok(&[
        "simulate",
        "--sensor",
        "cube1",
        "--trajectory",
        trajectory,
        "--out",
        s,
    ]);
    ok(&["track", s, "--sensor", "cube1", "--out", r]);
    (sim, run)
}

/// Writes the simulated truth as Odometry on `/odom`: odometry frame = floor frame moved by the
/// inverse of (30°, (1.5, −0.7) m), clock = track clock + 0.23 s, plus a position error of `drift`
/// times the distance travelled along the odometry frame's (cos 20°, sin 20°).
fn write_odometry(sim: &Path, bag: &Path, drift: f64) {
    let scenario = Scenario::load(&sim.join("scenario.toml")).unwrap();
    let simulator = Simulator::new(&scenario).unwrap();
    let (s, c) = (-YAW_DEG.to_radians()).sin_cos();
    let rotate = |q: [f64; 2]| [c * q[0] - s * q[1], s * q[0] + c * q[1]];
    let odom_from_floor = |p: [f64; 2]| rotate([p[0] - SHIFT_M[0], p[1] - SHIFT_M[1]]);
    let u = [20f64.to_radians().cos(), 20f64.to_radians().sin()];
    let mut rec = McapRecorder::create(bag).unwrap();
    let mut travelled = 0.0;
    let mut last: Option<[f64; 2]> = None;
    let n = ((scenario.duration_s + 1.0) * ODOM_HZ) as usize;
    for k in 0..=n {
        let stamp_s = k as f64 / ODOM_HZ;
        let t = simulator.truth(0, stamp_s - OFFSET_S, 0);
        let p = [t.x_m, t.y_m];
        if let Some(q) = last {
            travelled += (p[0] - q[0]).hypot(p[1] - q[1]);
        }
        last = Some(p);
        let o = odom_from_floor(p);
        let v = rotate([t.vx_mps, t.vy_mps]);
        let odom = OdometryData {
            x_m: o[0] + drift * travelled * u[0],
            y_m: o[1] + drift * travelled * u[1],
            heading_rad: t.heading_rad - YAW_DEG.to_radians(),
            vx_mps: v[0],
            vy_mps: v[1],
            ..OdometryData::default()
        };
        rec.write_odometry("/odom", "odom", stamp_s, &odom).unwrap();
    }
    rec.finish().unwrap();
}

/// `name: value` of a line of eval's output whose label starts with `name`.
fn field<'a>(out: &'a str, name: &str) -> &'a str {
    out.lines()
        .find(|l| l.starts_with(name))
        .unwrap_or_else(|| panic!("no `{name}` line in\n{out}"))
        .split_once(':')
        .unwrap()
        .1
        .trim()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn number(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("no number `{key}` in {v}"))
}

#[test]
fn odometry_in_another_frame_and_clock_is_aligned_and_scored_like_truth_csv() {
    let dir = tempfile::tempdir().unwrap();
    let (sim, run) = simulate_and_track(dir.path(), "turn");
    let bag = dir.path().join("odom.mcap");
    write_odometry(&sim, &bag, 0.0);
    let tracks = run.join("tracks.csv");
    let t = tracks.to_str().unwrap();
    let detections = run.join("detections.csv");
    let d = detections.to_str().unwrap();
    let (odom_json, csv_json, aligned_csv_json) = (
        dir.path().join("odom.json"),
        dir.path().join("csv.json"),
        dir.path().join("aligned_csv.json"),
    );
    let out = ok(&[
        "eval",
        "--truth",
        bag.to_str().unwrap(),
        "--truth-topic",
        "/odom",
        "--tracks",
        t,
        "--detections",
        d,
        "--json",
        odom_json.to_str().unwrap(),
    ]);
    println!("{out}");
    let truth_csv = sim.join("truth.csv");
    let truth = truth_csv.to_str().unwrap();
    ok(&[
        "eval",
        "--truth",
        truth,
        "--tracks",
        t,
        "--json",
        csv_json.to_str().unwrap(),
    ]);
    // The same alignment on the simulator's truth, read as poses.
    let aligned = ok(&[
        "eval",
        "--truth",
        truth,
        "--align",
        "se2",
        "--tracks",
        t,
        "--json",
        aligned_csv_json.to_str().unwrap(),
    ]);
    println!("{aligned}");
    let (odom, csv, aligned) = (json(&odom_json), json(&csv_json), json(&aligned_csv_json));
    // The tracks are the reference the odometry is aligned to, and they carry the tracker's own lag
    // and bias (tens of ms, a few mm: docs/recordings.md, "Odometry as ground truth"). The same
    // alignment of the exact floor-frame truth measures them; the odometry's alignment must be that
    // one composed with the frame and clock the odometry was written in.
    let (a, r) = (&odom["alignment"], &aligned["alignment"]);
    let t_of = |v: &serde_json::Value| {
        let t = v["t_m"].as_array().unwrap();
        [t[0].as_f64().unwrap(), t[1].as_f64().unwrap()]
    };
    let (offset, yaw_deg, t_m) = (
        number(a, "time_offset_s"),
        number(a, "yaw_rad").to_degrees(),
        t_of(a),
    );
    let (r_offset, r_yaw) = (number(r, "time_offset_s"), number(r, "yaw_rad"));
    let r_t = t_of(r);
    let (rs, rc) = r_yaw.sin_cos();
    let want_t = [
        rc * SHIFT_M[0] - rs * SHIFT_M[1] + r_t[0],
        rs * SHIFT_M[0] + rc * SHIFT_M[1] + r_t[1],
    ];
    let want_yaw_deg = r_yaw.to_degrees() + YAW_DEG;
    let want_offset = r_offset + OFFSET_S;
    let (rmse_odom, rmse_csv, rmse_aligned) = (
        number(&odom, "position_rmse_m"),
        number(&csv, "position_rmse_m"),
        number(&aligned, "position_rmse_m"),
    );
    println!(
        "odometry: offset {offset:.4} s, yaw {yaw_deg:.3} deg, t ({:.4}, {:.4}) m; \
         expected from the tracks' own alignment ({r_offset:+.4} s, {:+.3} deg, ({:+.4}, {:+.4}) m): \
         {want_offset:.4} s, {want_yaw_deg:.3} deg, ({:.4}, {:.4}) m; \
         written: {OFFSET_S} s, {YAW_DEG} deg, {SHIFT_M:?} m; \
         position RMSE: odometry {rmse_odom:.5} m, truth.csv aligned {rmse_aligned:.5} m, \
         truth.csv as is {rmse_csv:.5} m",
        t_m[0],
        t_m[1],
        r_yaw.to_degrees(),
        r_t[0],
        r_t[1],
        want_t[0],
        want_t[1],
    );
    assert!(
        (offset - want_offset).abs() < 0.005,
        "offset {offset} s, want {want_offset}"
    );
    assert!(
        (yaw_deg - want_yaw_deg).abs() < 0.2,
        "yaw {yaw_deg}, want {want_yaw_deg}"
    );
    assert!(
        (t_m[0] - want_t[0]).hypot(t_m[1] - want_t[1]) < 0.01,
        "translation {t_m:?}, want {want_t:?}"
    );
    assert!(
        (rmse_odom - rmse_aligned).abs() < 0.002,
        "{rmse_odom} vs {rmse_aligned}"
    );
    // Against the written values the tracker's lag and bias remain: small, but not zero.
    assert!((offset - OFFSET_S).abs() < 0.05, "offset {offset}");
    assert!((yaw_deg - YAW_DEG).abs() < 1.0, "yaw {yaw_deg}");
    assert!(
        (t_m[0] - SHIFT_M[0]).hypot(t_m[1] - SHIFT_M[1]) < 0.03,
        "{t_m:?}"
    );
    assert!(
        (rmse_odom - rmse_csv).abs() < 0.01,
        "{rmse_odom} vs {rmse_csv}"
    );
    assert!(field(&out, "time offset").starts_with("+0.2"), "{out}");
    // --align none on the odometry: the wrong frame shows as a metre-sized error.
    let none = ok(&[
        "eval",
        "--truth",
        bag.to_str().unwrap(),
        "--truth-topic",
        "/odom",
        "--align",
        "none",
        "--tracks",
        t,
    ]);
    assert!(field(&none, "position RMSE").ends_with(" cm"), "{none}");
    // track --truth=BAG --truth-topic scores in the same run.
    let again = dir.path().join("again");
    let truth_arg = format!("--truth={}", bag.display());
    let out = ok(&[
        "track",
        sim.to_str().unwrap(),
        "--sensor",
        "cube1",
        "--out",
        again.to_str().unwrap(),
        &truth_arg,
        "--truth-topic",
        "/odom",
    ]);
    assert!(out.contains("time offset:"), "{out}");
    let e = json(&again.join("eval.json"));
    assert!(
        (number(&e, "position_rmse_m") - rmse_odom).abs() < 1e-9,
        "{e}"
    );
}

/// The camera's tracks lag the robot by a few milliseconds only (the Cube's by ~12 ms: its 4.4 Hz
/// frames are stamped at the middle of a 0.23 s scan, and the filter follows a 0.2 m/s robot from
/// those), so against the camera's tracks the alignment recovers the clock and frame the odometry
/// was written in within the bar: 5 ms, 0.2°, 1 cm. The metrics against the aligned
/// odometry equal those against the simulator's exact truth under the same alignment within 2 mm.
/// Same alignment code as `eval --truth REC` (`startrack::eval::odometry::align_truth`), run on the
/// library's in-memory tracks, since a camera run's frames are ~4 MB each on disk.
#[test]
fn camera_tracks_recover_the_written_frame_and_clock() {
    use startrack::eval::odometry::{AlignOptions, align_truth};
    use startrack::io::poses::Pose2;
    use startrack::{Config, RobotModel, Sensor};

    let mut scenario = Scenario::preset(Sensor::D435i, startrack::sim::Trajectory::turn());
    // A third of the camera's 30 Hz keeps the test short; the filter lag grows with the frame
    // interval, so 30 Hz only does better.
    scenario.stereo.rate_hz = 10.0;
    // The exact URDF: a robot as built biases its track by its outline's deviation (millimetres,
    // the same in every frame), and a bias along the path is a clock offset to the alignment
    // (bias / speed: on seed 0's robot as built −18 ms against the exact truth, 0.2 m/s).
    scenario.robot.as_built = None;
    let robot = RobotModel::turtlebot4();
    let run = startrack::experiment::run_simulated(
        &scenario,
        &Config::preset(Sensor::D435i),
        &robot,
        |_, _| {},
    )
    .unwrap();
    let simulator = Simulator::new(&scenario).unwrap();
    let (s, c) = (-YAW_DEG.to_radians()).sin_cos();
    let odom_from_floor = |p: [f64; 2]| {
        let q = [p[0] - SHIFT_M[0], p[1] - SHIFT_M[1]];
        [c * q[0] - s * q[1], s * q[0] + c * q[1]]
    };
    let n = ((scenario.duration_s + 1.0) * ODOM_HZ) as usize;
    let odometry: Vec<Pose2> = (0..=n)
        .map(|k| {
            let stamp_s = k as f64 / ODOM_HZ;
            let t = simulator.truth(0, stamp_s - OFFSET_S, 0);
            let o = odom_from_floor([t.x_m, t.y_m]);
            Pose2 {
                stamp_s,
                x_m: o[0],
                y_m: o[1],
                heading_rad: Some(t.heading_rad - YAW_DEG.to_radians()),
            }
        })
        .collect();
    let options = AlignOptions::default();
    let aligned = align_truth(&odometry, &run.tracks, &options, "odometry", 50).unwrap();
    let r = &aligned.report;
    let (yaw_deg, t_m) = (r.yaw_rad.to_degrees(), r.t_m);
    // The exact truth as poses in the floor frame, under the same alignment.
    let exact: Vec<Pose2> = run
        .truth
        .iter()
        .map(|t| Pose2 {
            stamp_s: t.stamp_s,
            x_m: t.x_m,
            y_m: t.y_m,
            heading_rad: Some(t.heading_rad),
        })
        .collect();
    let reference = align_truth(&exact, &run.tracks, &options, "truth", 50).unwrap();
    // As `eval` does: the track rows the poses cover.
    let eval = |truth: &[startrack::runfiles::TruthRow]| {
        let covered: std::collections::HashSet<usize> = truth.iter().map(|t| t.frame).collect();
        let mut tracks = run.tracks.clone();
        tracks.retain(|r| covered.contains(&r.frame));
        startrack::eval::evaluate(truth, &tracks, None, &robot, &Default::default())
            .unwrap()
            .position_rmse_m
            .unwrap()
    };
    let (rmse_odom, rmse_exact) = (eval(&aligned.truth), eval(&reference.truth));
    println!(
        "camera: offset {:.4} s, yaw {yaw_deg:.3} deg, t ({:.4}, {:.4}) m; written {OFFSET_S} s, \
         {YAW_DEG} deg, {SHIFT_M:?} m; the exact truth's own alignment: {:+.4} s, {:+.3} deg, \
         ({:+.4}, {:+.4}) m; position RMSE {rmse_odom:.5} m vs {rmse_exact:.5} m",
        r.time_offset_s,
        t_m[0],
        t_m[1],
        reference.report.time_offset_s,
        reference.report.yaw_rad.to_degrees(),
        reference.report.t_m[0],
        reference.report.t_m[1],
    );
    assert!(
        (r.time_offset_s - OFFSET_S).abs() < 0.005,
        "offset {}",
        r.time_offset_s
    );
    assert!((yaw_deg - YAW_DEG).abs() < 0.2, "yaw {yaw_deg}");
    assert!(
        (t_m[0] - SHIFT_M[0]).hypot(t_m[1] - SHIFT_M[1]) < 0.01,
        "{t_m:?}"
    );
    assert!(
        (rmse_odom - rmse_exact).abs() < 0.002,
        "{rmse_odom} vs {rmse_exact}"
    );
}

#[test]
fn windowed_alignment_reports_a_drift_of_one_percent() {
    let dir = tempfile::tempdir().unwrap();
    // Three laps of an oval in front of the Cube at 0.3 m/s: 10.8 m in 36 s. It keeps 11 cm clear
    // of the chair at (1.4, -1.1): an oval that passed under the edge of its seat (0.45 m, in the
    // band above the height cap) lost a third of its frames to the cut-object test, and with them
    // the windows that pin the drift.
    let oval = dir.path().join("oval.toml");
    let lap = "{ kind = \"straight\", length_m = 0.7 },\n\
               { kind = \"arc\", radius_m = 0.35, angle_deg = -180.0 },\n";
    std::fs::write(
        &oval,
        format!(
            "speed_mps = 0.3\nstart_m = [1.65, -0.6]\nheading_deg = 90.0\nsegments = [\n{}]\n",
            lap.repeat(6)
        ),
    )
    .unwrap();
    let (sim, run) = simulate_and_track(dir.path(), oval.to_str().unwrap());
    let bag = dir.path().join("odom.mcap");
    write_odometry(&sim, &bag, 0.01);
    let out_json = dir.path().join("window.json");
    let out = ok(&[
        "eval",
        "--truth",
        bag.to_str().unwrap(),
        "--truth-topic",
        "/odom",
        "--align",
        "window",
        "--window-s",
        "8",
        "--tracks",
        run.join("tracks.csv").to_str().unwrap(),
        "--json",
        out_json.to_str().unwrap(),
    ]);
    println!("{out}");
    let windowed = json(&out_json);
    let a = &windowed["alignment"];
    let drift = number(a, "drift_rate");
    // The windows follow the drift: the metrics stay near those against the exact truth, which one
    // transform for the whole run cannot do.
    let tracks = run.join("tracks.csv");
    let mut rmse = Vec::new();
    for (truth, extra) in [
        (sim.join("truth.csv"), vec![]),
        (bag.clone(), vec!["--truth-topic", "/odom"]),
    ] {
        let j = dir.path().join("other.json");
        let mut args = vec![
            "eval",
            "--truth",
            truth.to_str().unwrap(),
            "--tracks",
            tracks.to_str().unwrap(),
            "--json",
            j.to_str().unwrap(),
        ];
        args.extend(extra);
        ok(&args);
        rmse.push(number(&json(&j), "position_rmse_m"));
    }
    let rmse_window = number(&windowed, "position_rmse_m");
    println!(
        "drift rate {drift:.5} (true 0.01); position RMSE: windows {rmse_window:.4} m, one \
         transform {:.4} m, truth.csv {:.4} m",
        rmse[1], rmse[0]
    );
    assert!((drift - 0.01).abs() < 0.002, "drift rate {drift}");
    assert!(
        (rmse_window - rmse[0]).abs() < 0.01,
        "windows {rmse_window} vs truth.csv {}",
        rmse[0]
    );
    assert!(
        field(&out, "drift rate").contains("% of distance travelled"),
        "{out}"
    );
}

// ---------------------------------------------------------------------------------------------
// The reader's errors

/// A short odometry bag in the floor frame.
fn small_bag(path: &Path) {
    let mut rec = McapRecorder::create(path).unwrap();
    for k in 0..200 {
        let t = k as f64 * 0.02;
        let odom = OdometryData {
            x_m: 0.2 * t,
            y_m: 0.1 * t * t,
            heading_rad: 0.1 * t,
            ..OdometryData::default()
        };
        rec.write_odometry("/odom", "odom", t, &odom).unwrap();
    }
    let cloud = startrack::PointCloud::from_points(vec![[1.0, 2.0, 3.0]]);
    rec.write_cloud("/points", "lidar", 0.0, &cloud).unwrap();
    rec.finish().unwrap();
}

fn query(topic: &str) -> PoseQuery {
    PoseQuery {
        topic: Some(topic.into()),
        ..PoseQuery::default()
    }
}

#[test]
fn pose_topics_read_and_wrong_ones_say_what_was_expected() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("odom.mcap");
    small_bag(&bag);
    let s = poses::read_poses(&bag, &query("/odom")).unwrap();
    assert_eq!(s.poses.len(), 200);
    assert_eq!(s.frame_id.as_deref(), Some("odom"));
    let p = s.poses[150];
    assert!(
        (p.x_m - 0.6).abs() < 1e-9 && (p.y_m - 0.9).abs() < 1e-9,
        "{p:?}"
    );
    assert!((p.heading_rad.unwrap() - 0.3).abs() < 1e-9, "{p:?}");
    // The same poses from a .db3 bag.
    let db3 = dir.path().join("odom.db3");
    let mut rec = startrack::io::Db3Recorder::create(&db3).unwrap();
    for q in &s.poses {
        let odom = OdometryData {
            x_m: q.x_m,
            y_m: q.y_m,
            heading_rad: q.heading_rad.unwrap(),
            ..OdometryData::default()
        };
        rec.write_odometry("/odom", "odom", q.stamp_s, &odom)
            .unwrap();
    }
    rec.finish().unwrap();
    let again = poses::read_poses(&db3, &query("/odom")).unwrap().poses;
    assert_eq!(again.len(), s.poses.len());
    for (a, b) in again.iter().zip(&s.poses) {
        assert_eq!((a.stamp_s, a.x_m, a.y_m), (b.stamp_s, b.x_m, b.y_m));
        assert!((a.heading_rad.unwrap() - b.heading_rad.unwrap()).abs() < 1e-12);
    }
    let errors = [
        (
            query("/nope"),
            "no topic `/nope` (pose topics: /odom (nav_msgs/Odometry)",
        ),
        (
            query("/points"),
            "topic `/points` is sensor_msgs/msg/PointCloud2; expected nav_msgs/Odometry",
        ),
        (
            PoseQuery::default(),
            "needs --truth-topic (pose topics: /odom",
        ),
        (
            PoseQuery {
                frame: Some("odom".into()),
                ..query("/odom")
            },
            "apply to tf2_msgs/TFMessage topics",
        ),
    ];
    for (q, want) in errors {
        let e = poses::read_poses(&bag, &q).unwrap_err().to_string();
        assert!(e.contains(want) && e.contains("odom.mcap"), "{e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }
    // Through the binary: one line naming the file and topic.
    let out = startrack(&[
        "eval",
        "--truth",
        bag.to_str().unwrap(),
        "--truth-topic",
        "/nope",
        "--tracks",
        "x.csv",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.lines().count() == 1, "{err}");
    assert!(err.contains("odom.mcap") && err.contains("/nope"), "{err}");
    // CSV poses: by header; missing columns and bad numbers name the line.
    let csv = dir.path().join("poses.csv");
    std::fs::write(&csv, "stamp_s,x_m,y_m\n0,0,0\n1,1,0\n").unwrap();
    let s = poses::read_poses(&csv, &PoseQuery::default()).unwrap();
    assert_eq!(s.poses.len(), 2);
    std::fs::write(&csv, "time,x,y\n0,0,0\n").unwrap();
    let e = poses::read_poses(&csv, &PoseQuery::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("poses.csv: line 1") && e.contains("stamp_s,x_m,y_m"),
        "{e}"
    );
    let e = poses::read_poses(&csv, &query("/odom"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("has no topics"), "{e}");
}

/// Truncations and seeded byte flips of an odometry bag: errors name the file on one line, never a
/// panic (as `tests/io_bags.rs` does for the frame readers).
#[test]
fn damaged_odometry_bags_give_one_line_errors_never_panics() {
    let dir = tempfile::tempdir().unwrap();
    let original = dir.path().join("odom.mcap");
    small_bag(&original);
    let db3 = dir.path().join("odom.db3");
    {
        let mut rec = startrack::io::Db3Recorder::create(&db3).unwrap();
        for k in 0..50 {
            rec.write_odometry("/odom", "odom", k as f64 * 0.1, &OdometryData::default())
                .unwrap();
        }
        rec.finish().unwrap();
    }
    for (seed, file) in [(21u64, &original), (22, &db3)] {
        let bytes = std::fs::read(file).unwrap();
        let copy = dir.path().join(format!(
            "copy.{}",
            file.extension().unwrap().to_str().unwrap()
        ));
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut cases: Vec<(String, Vec<u8>)> = (0..24)
            .map(|k| bytes.len() * k / 24)
            .chain([1, 8, 13, 100, bytes.len() - 1])
            .chain((0..12).map(|_| rng.random_range(0..bytes.len())))
            .map(|n| (format!("truncated to {n}"), bytes[..n].to_vec()))
            .collect();
        for m in 0..32 {
            let mut b = bytes.clone();
            let mut at = Vec::new();
            for _ in 0..1 + m % 6 {
                let i = if m % 2 == 0 {
                    rng.random_range(0..bytes.len().min(4096))
                } else {
                    rng.random_range(0..bytes.len())
                };
                b[i] ^= 1 << rng.random_range(0..8);
                at.push(i);
            }
            cases.push((format!("bytes flipped at {at:?}"), b));
        }
        let mut failures = 0;
        for (what, b) in cases {
            std::fs::write(&copy, &b).unwrap();
            let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
                poses::read_poses(&copy, &query("/odom")).map(|s| s.poses.len())
            }));
            match result.unwrap_or_else(|_| panic!("{}: {what}: panicked", file.display())) {
                Ok(_) => {}
                Err(e) => {
                    failures += 1;
                    let e = e.to_string();
                    assert!(e.contains(copy.to_str().unwrap()), "{what}: {e}");
                    assert_eq!(e.lines().count(), 1, "{what}: {e}");
                }
            }
        }
        assert!(failures > 10, "{}: {failures} errors", file.display());
    }
}

#[test]
fn tf_transforms_between_two_named_frames_are_read() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("tf.mcap");
    let mut rec = McapRecorder::create(&bag).unwrap();
    let mut e = startrack::internals::io::cdr::Encoder::new();
    for k in 0..20 {
        let t = 1.0 + 0.1 * k as f64;
        e.reset();
        // Two transforms per message: the wanted odom -> base_link after an unrelated one.
        e.sequence_len(2);
        for (parent, child, x) in [
            ("base_link", "laser", 0.1),
            ("odom", "base_link", 0.05 * k as f64),
        ] {
            e.header(t, parent);
            e.string(child);
            let yaw: f64 = 0.02 * k as f64;
            let (s, c) = (yaw / 2.0).sin_cos();
            for v in [x, -x, 0.0, 0.0, 0.0, s, c] {
                e.f64(v);
            }
        }
        rec.write_serialized(
            "/tf",
            "tf2_msgs/msg/TFMessage",
            "",
            (t * 1e9) as u64,
            e.as_bytes(),
        )
        .unwrap();
    }
    rec.finish().unwrap();
    let q = PoseQuery {
        topic: Some("/tf".into()),
        frame: Some("odom".into()),
        child_frame: Some("/base_link".into()),
    };
    let s = poses::read_poses(&bag, &q).unwrap();
    assert_eq!(s.poses.len(), 20);
    let p = s.poses[10];
    assert!(
        (p.stamp_s - 2.0).abs() < 1e-9 && (p.x_m - 0.5).abs() < 1e-12,
        "{p:?}"
    );
    assert!((p.heading_rad.unwrap() - 0.2).abs() < 1e-12, "{p:?}");
    let e = poses::read_poses(&bag, &query("/tf"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("needs --truth-frame and --truth-child-frame"),
        "{e}"
    );
    let q = PoseQuery {
        child_frame: Some("wheel".into()),
        ..q
    };
    let e = poses::read_poses(&bag, &q).unwrap_err().to_string();
    assert!(
        e.contains("no transform from `odom` to `wheel` in 20 messages"),
        "{e}"
    );
    // A recording given to eval without --truth-topic: the error lists its pose topics.
    let out = startrack(&[
        "eval",
        "--truth",
        bag.to_str().unwrap(),
        "--tracks",
        "x.csv",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("needs --truth-topic (pose topics: /tf (tf2_msgs/TFMessage))"),
        "{err}"
    );
}

fn ros1_record(fields: &[(&str, &[u8])], data: &[u8]) -> Vec<u8> {
    let mut h = Vec::new();
    for (k, v) in fields {
        h.extend_from_slice(&((k.len() + 1 + v.len()) as u32).to_le_bytes());
        h.extend_from_slice(k.as_bytes());
        h.push(b'=');
        h.extend_from_slice(v);
    }
    let mut r = Vec::new();
    r.extend_from_slice(&(h.len() as u32).to_le_bytes());
    r.extend_from_slice(&h);
    r.extend_from_slice(&(data.len() as u32).to_le_bytes());
    r.extend_from_slice(data);
    r
}

/// A `nav_msgs/Odometry` in ROS 1 serialisation (header with seq, no alignment).
fn ros1_odometry(seq: u32, secs: u32, x: f64, yaw: f64) -> Vec<u8> {
    let mut b = Vec::new();
    for v in [seq, secs, 0] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for s in ["odom", "base_link"] {
        b.extend_from_slice(&(s.len() as u32).to_le_bytes());
        b.extend_from_slice(s.as_bytes());
    }
    let (s, c) = (yaw / 2.0).sin_cos();
    for v in [x, 2.0 * x, 0.0, 0.0, 0.0, s, c] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.extend(std::iter::repeat_n(0u8, (36 + 6 + 36) * 8));
    b
}

/// Odometry from a ROS 1 bag (one uncompressed chunk, no index: read by scanning), and the same
/// bag damaged.
#[test]
fn ros1_odometry_reads_and_damaged_copies_fail_on_one_line() {
    let fields = ros1_record(
        &[
            ("topic", b"/odom"),
            ("type", b"nav_msgs/Odometry"),
            ("md5sum", b"cd5e73d190d741a2f92e81eda573aca7"),
            ("message_definition", b"..."),
        ],
        &[],
    );
    let conn = ros1_record(
        &[
            ("op", &[7]),
            ("conn", &0u32.to_le_bytes()),
            ("topic", b"/odom"),
        ],
        &fields[4..fields.len() - 4],
    );
    let mut records = conn;
    for i in 0..30u32 {
        let mut time = (100 + i).to_le_bytes().to_vec();
        time.extend_from_slice(&0u32.to_le_bytes());
        records.extend(ros1_record(
            &[("op", &[2]), ("conn", &0u32.to_le_bytes()), ("time", &time)],
            &ros1_odometry(i, 100 + i, 0.1 * f64::from(i), 0.01 * f64::from(i)),
        ));
    }
    let mut bag = b"#ROSBAG V2.0\n".to_vec();
    bag.extend(ros1_record(
        &[
            ("op", &[3]),
            ("index_pos", &0u64.to_le_bytes()),
            ("conn_count", &1u32.to_le_bytes()),
            ("chunk_count", &1u32.to_le_bytes()),
        ],
        &[b' '; 4000],
    ));
    bag.extend(ros1_record(
        &[
            ("op", &[5]),
            ("compression", b"none"),
            ("size", &(records.len() as u32).to_le_bytes()),
        ],
        &records,
    ));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("odom.bag");
    std::fs::write(&path, &bag).unwrap();
    let s = poses::read_poses(&path, &query("/odom")).unwrap();
    assert_eq!(s.poses.len(), 30);
    let p = s.poses[20];
    assert_eq!(p.stamp_s, 120.0);
    assert!(
        (p.x_m - 2.0).abs() < 1e-12 && (p.y_m - 4.0).abs() < 1e-12,
        "{p:?}"
    );
    assert!((p.heading_rad.unwrap() - 0.2).abs() < 1e-12, "{p:?}");
    let copy = dir.path().join("copy.bag");
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    for m in 0..60 {
        let mut b = bag.clone();
        if m % 2 == 0 {
            b.truncate(rng.random_range(0..bag.len()));
        } else {
            let i = rng.random_range(0..bag.len());
            b[i] ^= 1 << rng.random_range(0..8);
        }
        std::fs::write(&copy, &b).unwrap();
        let r = std::panic::catch_unwind(AssertUnwindSafe(|| {
            poses::read_poses(&copy, &query("/odom")).map(|s| s.poses.len())
        }))
        .unwrap_or_else(|_| panic!("case {m}: panicked"));
        if let Err(e) = r {
            let e = e.to_string();
            assert!(
                e.contains("copy.bag") && e.lines().count() == 1,
                "case {m}: {e}"
            );
        } else if m % 2 == 0 {
            panic!("case {m}: a truncated bag read without an error");
        }
    }
}

/// The simulator's MCAP with several robots: `/truth` carries one Odometry per robot per frame,
/// `child_frame_id` `robot_<id>`. Read back one robot at a time (`--truth-child-frame`), every
/// robot's poses are its rows of truth.csv; the twist (in the body frame) is their velocity; and
/// reading the topic without choosing a robot is a one-line error naming the robots.
#[test]
fn simulated_mcap_truth_of_several_robots_reads_back_as_truth_csv() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim");
    ok(&[
        "simulate",
        "--sensor",
        "cube1",
        "--robots",
        "2",
        "--seed",
        "3",
        "--format",
        "mcap",
        "--out",
        sim.to_str().unwrap(),
    ]);
    let truth = startrack::runfiles::read_truth(&sim.join("truth.csv")).unwrap();
    let bag = sim.join("run.mcap");
    let mut read_robots = 0;
    for k in 0..2u32 {
        let q = PoseQuery {
            topic: Some("/truth".into()),
            child_frame: Some(format!("robot_{k}")),
            ..PoseQuery::default()
        };
        let series = poses::read_poses(&bag, &q).unwrap();
        assert_eq!(series.frame_id.as_deref(), Some("floor"));
        let rows: Vec<_> = truth.iter().filter(|t| t.robot_id == k).collect();
        assert!(rows.len() > 20, "robot {k}: {} rows", rows.len());
        assert_eq!(series.poses.len(), rows.len(), "robot {k}");
        for (p, t) in series.poses.iter().zip(&rows) {
            assert!(
                (p.stamp_s - t.stamp_s).abs() < 1e-9,
                "robot {k} frame {}",
                t.frame
            );
            assert_eq!(
                (p.x_m, p.y_m),
                (t.x_m, t.y_m),
                "robot {k} frame {}",
                t.frame
            );
            let dh = p.heading_rad.unwrap() - t.heading_rad;
            assert!(dh.sin().abs() < 1e-12 && dh.cos() > 0.0, "robot {k}");
        }
        read_robots += 1;
    }
    assert_eq!(read_robots, 2);
    // The twist: per message, the child frame and the body-frame velocity rotated back to the floor.
    let bytes = std::fs::read(&bag).unwrap();
    let mut twists = 0;
    let mut per_frame: std::collections::BTreeMap<u64, Vec<String>> = Default::default();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != "/truth" {
            continue;
        }
        let mut d = startrack::internals::io::cdr::Decoder::cdr(&m.data).unwrap();
        let (stamp_ns, _) = d.header().unwrap();
        let child = d.string().unwrap().to_string();
        per_frame
            .entry(stamp_ns as u64)
            .or_default()
            .push(child.clone());
        let id: u32 = child.strip_prefix("robot_").unwrap().parse().unwrap();
        let t = truth
            .iter()
            .find(|t| t.robot_id == id && ((t.stamp_s * 1e9).round() as i64 - stamp_ns).abs() <= 1)
            .unwrap();
        for _ in 0..(7 + 36) {
            d.f64().unwrap();
        }
        let (fwd, left) = (d.f64().unwrap(), d.f64().unwrap());
        let (s, c) = t.heading_rad.sin_cos();
        assert!((c * fwd - s * left - t.vx_mps).abs() < 1e-9, "{child}");
        assert!((s * fwd + c * left - t.vy_mps).abs() < 1e-9, "{child}");
        twists += 1;
    }
    assert_eq!(twists, truth.len());
    assert!(
        per_frame.values().all(|c| c == &["robot_0", "robot_1"]),
        "one message per robot per frame, by id"
    );
    // Without a choice: an error naming both robots and the option.
    let q = PoseQuery {
        topic: Some("/truth".into()),
        ..PoseQuery::default()
    };
    let e = poses::read_poses(&bag, &q).unwrap_err().to_string();
    assert!(
        e.contains("robot_0, robot_1") && e.contains("--truth-child-frame"),
        "{e}"
    );
    let q = PoseQuery {
        topic: Some("/truth".into()),
        child_frame: Some("robot_7".into()),
        ..PoseQuery::default()
    };
    let e = poses::read_poses(&bag, &q).unwrap_err().to_string();
    assert!(e.contains("robot_7"), "{e}");
}
