//! Evaluation and plots: metrics on synthetic runs with known answers, loader errors, the `startrack
//! eval` command end to end on generated files, and the SVG figures' structure.

use std::f64::consts::{PI, TAU};
use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

use startrack::RobotModel;
use startrack::TrackStatus;
use startrack::eval::{self, EvalError, EvalOptions};
use startrack::internals::eval::shape;
use startrack::plot::{self, DetectionFigure, FramePoints, TrackingFigure};
use startrack::runfiles::{self, DetectionRow, TrackRow, TruthRow};

const N_RADII: usize = 10;

/// A robot driving a circle of radius 1 m at 0.2 m/s, 10 Hz.
fn circle_truth(frames: usize) -> Vec<TruthRow> {
    (0..frames)
        .map(|k| {
            let t = 0.1 * k as f64;
            let a = 0.2 * t;
            TruthRow {
                frame: k,
                stamp_s: t,
                x_m: 2.0 + a.cos(),
                y_m: a.sin(),
                heading_rad: wrap(a + PI / 2.0),
                vx_mps: -0.2 * a.sin(),
                vy_mps: 0.2 * a.cos(),
                visible_points: 200,
                robot_id: 0,
            }
        })
        .collect()
}

fn wrap(a: f64) -> f64 {
    startrack::internals::geometry::wrap_angle(a)
}

/// A track equal to the truth, with the footprint's radii at the test angles and covariance `p`.
fn perfect_track(t: &TruthRow, robot: &RobotModel, p: [f64; 3]) -> TrackRow {
    let fp = robot.footprint(64);
    TrackRow {
        frame: t.frame,
        stamp_s: t.stamp_s,
        status: TrackStatus::Tracking,
        x_m: Some(t.x_m),
        y_m: Some(t.y_m),
        heading_rad: Some(t.heading_rad),
        psi_rad: Some(t.heading_rad),
        vx_mps: Some(t.vx_mps),
        vy_mps: Some(t.vy_mps),
        yaw_rate_rps: Some(0.2),
        pxx_m2: Some(p[0]),
        pxy_m2: Some(p[1]),
        pyy_m2: Some(p[2]),
        pos_std_m: Some(((p[0] + p[2]) / 2.0).sqrt()),
        radii_m: (0..N_RADII)
            .map(|i| shape::radius_along(&fp, TAU * i as f64 / N_RADII as f64).unwrap())
            .collect(),
        track_id: None,
    }
}

fn cylinder_robot(radius_m: f64) -> RobotModel {
    let urdf = format!(
        r#"<robot name="disc"><link name="base"><collision><origin xyz="0 0 0.1"/>
           <geometry><cylinder radius="{radius_m}" length="0.2"/></geometry></collision></link></robot>"#
    );
    RobotModel::from_urdf_str(&urdf, Path::new("disc.urdf")).unwrap()
}

#[test]
fn a_perfect_track_has_zero_error_and_unit_iou() {
    let robot = RobotModel::turtlebot4();
    let truth = circle_truth(50);
    let tracks: Vec<TrackRow> = truth
        .iter()
        .map(|t| perfect_track(t, &robot, [1e-4, 0.0, 1e-4]))
        .collect();
    let (m, series) =
        eval::evaluate_series(&truth, &tracks, None, &robot, &EvalOptions::default()).unwrap();
    assert_eq!(m.frames, 50);
    assert_eq!(m.track_frames, 50);
    assert!(m.position_rmse_m.unwrap() < 1e-12);
    assert!(m.velocity_rmse_mps.unwrap() < 1e-12);
    assert!(m.heading_rmse_rad.unwrap() < 1e-12);
    // 10 Hz: the heading counts from 2 s into the track, frames 20–49.
    assert_eq!(m.heading_frames, 30);
    assert!(m.radial_bias_m.unwrap().abs() < 1e-12 && m.tangential_std_m.unwrap() < 1e-12);
    assert!(m.mean_nees.unwrap() < 1e-12);
    // The footprint is a 64-gon, the estimate a 360-vertex contour through its radii.
    let iou = m.mean_iou.unwrap();
    assert!(iou > 0.99 && iou <= 1.0 + 1e-9, "{iou}");
    assert!(m.radial_rmse_m.unwrap() < 1e-9, "{:?}", m.radial_rmse_m);
    assert_eq!(series.len(), 50);
    assert!(series.iter().all(|e| e.iou.unwrap() > 0.99));
    assert!(m.detection_rate.is_none() && m.detected_fraction.is_none());
}

#[test]
fn an_offset_track_has_the_offset_as_rmse_and_a_known_nees() {
    let robot = RobotModel::turtlebot4();
    let truth = circle_truth(40);
    let tracks: Vec<TrackRow> = truth
        .iter()
        .map(|t| {
            let mut r = perfect_track(t, &robot, [0.01, 0.0, 0.04]);
            r.x_m = Some(t.x_m + 0.1);
            r
        })
        .collect();
    let m = eval::evaluate(&truth, &tracks, None, &robot, &EvalOptions::default()).unwrap();
    assert!((m.position_rmse_m.unwrap() - 0.1).abs() < 1e-12);
    // e = (0.1, 0), P = diag(0.01, 0.04): NEES = 0.01 / 0.01 = 1.
    assert!((m.mean_nees.unwrap() - 1.0).abs() < 1e-9);
    assert_eq!(m.nees_frames, 40);
    // Shape and radii are unchanged by the offset; the IoU drops to that of two 0.171 m discs 0.1 m
    // apart (the TurtleBot's footprint is round within 1 % of area).
    assert!(m.radial_rmse_m.unwrap() < 1e-9);
    let (r, d) = (0.171_f64, 0.1_f64);
    let lens = 2.0 * r * r * (d / (2.0 * r)).acos() - d / 2.0 * (4.0 * r * r - d * d).sqrt();
    let expected = lens / (2.0 * PI * r * r - lens);
    assert!(
        (m.mean_iou.unwrap() - expected).abs() < 0.01,
        "{:?} vs {expected}",
        m.mean_iou
    );
}

#[test]
fn correlated_covariance_nees() {
    // P = [[0.02, 0.01], [0.01, 0.02]], e = (0.1, 0.1): eᵀP⁻¹e = 0.0002 / 0.0003.
    let robot = RobotModel::turtlebot4();
    let truth = circle_truth(3);
    let tracks: Vec<TrackRow> = truth
        .iter()
        .map(|t| {
            let mut r = perfect_track(t, &robot, [0.02, 0.01, 0.02]);
            r.x_m = Some(t.x_m + 0.1);
            r.y_m = Some(t.y_m + 0.1);
            r
        })
        .collect();
    let m = eval::evaluate(&truth, &tracks, None, &robot, &EvalOptions::default()).unwrap();
    assert!((m.mean_nees.unwrap() - 2.0 / 3.0).abs() < 1e-9);
    // A non-positive-definite covariance is left out, not a NaN.
    let mut bad = tracks.clone();
    bad[0].pxy_m2 = Some(0.05);
    let m = eval::evaluate(&truth, &bad, None, &robot, &EvalOptions::default()).unwrap();
    assert_eq!(m.nees_frames, 2);
    assert!((m.mean_nees.unwrap() - 2.0 / 3.0).abs() < 1e-9);
}

#[test]
fn iou_of_offset_discs_matches_the_lens_area() {
    let (r, d) = (0.2_f64, 0.1_f64);
    let robot = cylinder_robot(r);
    let truth = vec![TruthRow {
        frame: 0,
        stamp_s: 0.0,
        x_m: 1.0,
        y_m: 0.5,
        heading_rad: 0.3,
        vx_mps: 0.0,
        vy_mps: 0.0,
        visible_points: 100,
        robot_id: 0,
    }];
    let mut track = TrackRow::none(0, 0.0);
    track.status = TrackStatus::Coasting;
    (track.x_m, track.y_m, track.psi_rad) = (Some(1.0 + d * 0.6), Some(0.5 + d * 0.8), Some(-1.0));
    track.radii_m = vec![r; N_RADII];
    let options = EvalOptions {
        footprint_segments: 720,
        contour_samples: 720,
        ..EvalOptions::default()
    };
    let m = eval::evaluate(&truth, &[track], None, &robot, &options).unwrap();
    let lens = 2.0 * r * r * (d / (2.0 * r)).acos() - d / 2.0 * (4.0 * r * r - d * d).sqrt();
    let expected = lens / (2.0 * PI * r * r - lens);
    let got = m.mean_iou.unwrap();
    assert!((got - expected).abs() < 1e-3, "{got} vs {expected}");
    assert!(m.radial_rmse_m.unwrap() < 1e-4);
    // Stationary: no heading error is measured.
    assert_eq!(m.heading_frames, 0);
    assert!(m.heading_rmse_rad.is_none());
}

#[test]
fn detection_rate_and_false_detections() {
    let mut truth = circle_truth(10);
    truth[8].visible_points = 49;
    truth[9].visible_points = 0;
    let at = |t: &TruthRow, dx: f64, detected: bool| DetectionRow {
        frame: t.frame,
        stamp_s: t.stamp_s,
        detected,
        cost: detected.then_some(0.5),
        points: Some(if detected { 120 } else { 0 }),
        x_m: detected.then_some(t.x_m + dx),
        y_m: detected.then_some(t.y_m),
        z_m: detected.then_some(0.17),
        l1_m: detected.then_some(0.34),
        l2_m: detected.then_some(0.34),
        l3_m: detected.then_some(0.3),
    };
    let dets: Vec<DetectionRow> = truth
        .iter()
        .map(|t| match t.frame {
            0..=4 => at(t, 0.1, true),
            5 => at(t, 0.3, true),  // elsewhere: a miss and a false detection
            6 => at(t, 0.0, false), // missed
            7 => at(t, 0.24, true), // inside the gate
            8 => at(t, 0.0, true),  // right, but the robot is barely visible: neither
            _ => at(t, 2.0, true),  // elsewhere while invisible: false
        })
        .collect();
    let robot = RobotModel::turtlebot4();
    let m = eval::evaluate(&truth, &[], Some(&dets), &robot, &EvalOptions::default()).unwrap();
    assert_eq!(m.visible_frames, 8);
    assert_eq!(m.detected_visible_frames, Some(6));
    assert_eq!(m.detection_rate, Some(0.75));
    assert_eq!(m.false_detections, Some(2));
    assert_eq!(m.detected_frames, Some(9));
    assert_eq!(m.detected_fraction, Some(0.9));
    assert_eq!(m.frames_without_detection_row, Some(0));
    assert_eq!(m.frames_without_track_row, 10);
    assert_eq!(m.track_frames, 0);
    // A tighter gate and a lower visibility threshold change the counts as they should.
    let options = EvalOptions {
        gate_m: 0.05,
        min_visible_points: 1,
        ..EvalOptions::default()
    };
    let m = eval::evaluate(&truth, &[], Some(&dets), &robot, &options).unwrap();
    assert_eq!(m.visible_frames, 9);
    assert_eq!(m.detected_visible_frames, Some(1)); // frame 8 only
    assert_eq!(m.false_detections, Some(8));
    // A truncated detections file: the missing frames count as not detected.
    let m = eval::evaluate(
        &truth,
        &[],
        Some(&dets[..5]),
        &robot,
        &EvalOptions::default(),
    )
    .unwrap();
    assert_eq!(m.detection_rate, Some(5.0 / 8.0));
    assert_eq!(m.frames_without_detection_row, Some(5));
}

#[test]
fn heading_error_is_wrapped_and_only_while_moving() {
    let robot = RobotModel::turtlebot4();
    let mut truth = circle_truth(2);
    truth[0].heading_rad = 3.1;
    truth[1].vx_mps = 0.01;
    truth[1].vy_mps = 0.02;
    let mut tracks: Vec<TrackRow> = truth
        .iter()
        .map(|t| perfect_track(t, &robot, [1e-4, 0.0, 1e-4]))
        .collect();
    tracks[0].heading_rad = Some(-3.1);
    tracks[1].heading_rad = Some(truth[1].heading_rad + 1.0);
    // The estimated speed of frame 1 is below 0.05 m/s; settling is tested below.
    tracks[1].vx_mps = Some(0.01);
    tracks[1].vy_mps = Some(0.02);
    let options = EvalOptions {
        heading_settle_s: 0.0,
        ..EvalOptions::default()
    };
    let (m, series) = eval::evaluate_series(&truth, &tracks, None, &robot, &options).unwrap();
    let expected = TAU - 6.2;
    assert!((series[0].heading_error_rad.unwrap() - expected).abs() < 1e-12);
    assert!(series[1].heading_error_rad.is_none());
    assert_eq!(m.heading_frames, 1);
    assert!((m.heading_rmse_rad.unwrap() - expected).abs() < 1e-12);
}

#[test]
fn heading_counts_after_the_track_has_settled_and_restarts_with_a_new_track() {
    let robot = RobotModel::turtlebot4();
    let truth = circle_truth(60);
    let mut tracks: Vec<TrackRow> = truth
        .iter()
        .map(|t| perfect_track(t, &robot, [1e-4, 0.0, 1e-4]))
        .collect();
    // A lost frame at 3.0 s: the next track's heading counts from 5.1 s (frame 51).
    tracks[30] = TrackRow::none(30, truth[30].stamp_s);
    let (m, series) =
        eval::evaluate_series(&truth, &tracks, None, &robot, &EvalOptions::default()).unwrap();
    let measured: Vec<usize> = series
        .iter()
        .filter(|e| e.heading_error_rad.is_some())
        .map(|e| e.frame)
        .collect();
    let want: Vec<usize> = (20..30).chain(51..60).collect();
    assert_eq!(measured, want);
    assert_eq!(m.heading_frames, 19);
}

#[test]
fn radial_and_tangential_bias_split_the_error_along_the_sensor_ray() {
    let robot = RobotModel::turtlebot4();
    let truth = circle_truth(20);
    // Every estimate 2 cm nearer the sensor (the floor-frame origin) and 1 cm counter-clockwise.
    let tracks: Vec<TrackRow> = truth
        .iter()
        .map(|t| {
            let mut r = perfect_track(t, &robot, [1e-4, 0.0, 1e-4]);
            let range = t.x_m.hypot(t.y_m);
            let (ux, uy) = (t.x_m / range, t.y_m / range);
            r.x_m = Some(t.x_m - 0.02 * ux - 0.01 * uy);
            r.y_m = Some(t.y_m - 0.02 * uy + 0.01 * ux);
            r
        })
        .collect();
    let m = eval::evaluate(&truth, &tracks, None, &robot, &EvalOptions::default()).unwrap();
    assert!((m.radial_bias_m.unwrap() + 0.02).abs() < 1e-9);
    assert!((m.tangential_bias_m.unwrap() - 0.01).abs() < 1e-9);
    assert!(m.radial_std_m.unwrap() < 1e-9 && m.tangential_std_m.unwrap() < 1e-9);
    assert!((m.position_rmse_m.unwrap() - 0.0005f64.sqrt()).abs() < 1e-9);
}

#[test]
fn frames_are_matched_by_index() {
    let robot = RobotModel::turtlebot4();
    let truth = circle_truth(6);
    let mut tracks: Vec<TrackRow> = truth
        .iter()
        .map(|t| perfect_track(t, &robot, [1e-4, 0.0, 1e-4]))
        .collect();
    tracks.reverse();
    tracks[0].x_m = tracks[0].x_m.map(|x| x + 0.3); // frame 5
    tracks.pop(); // frame 0 has no row: no track
    let (m, series) =
        eval::evaluate_series(&truth, &tracks, None, &robot, &EvalOptions::default()).unwrap();
    assert_eq!(m.frames_without_track_row, 1);
    assert_eq!(m.track_frames, 5);
    assert_eq!(series[0].status, TrackStatus::None);
    assert!((series[5].position_error_m.unwrap() - 0.3).abs() < 1e-12);
    assert!((m.position_rmse_m.unwrap() - (0.09_f64 / 5.0).sqrt()).abs() < 1e-12);

    let mut extra = tracks.clone();
    extra[1].frame = 17;
    let e = eval::evaluate(&truth, &extra, None, &robot, &EvalOptions::default()).unwrap_err();
    assert!(
        matches!(
            e,
            EvalError::FrameNotInTruth {
                file: "tracks",
                frame: 17,
                count: 1
            }
        ),
        "{e}"
    );
    let mut dup = tracks.clone();
    dup[1].frame = dup[2].frame;
    let e = eval::evaluate(&truth, &dup, None, &robot, &EvalOptions::default()).unwrap_err();
    assert!(
        e.to_string().contains("tracks") && e.to_string().contains("twice"),
        "{e}"
    );
}

// ---- files ----------------------------------------------------------------------------------------

fn truth_csv(rows: &[TruthRow]) -> String {
    let mut s = String::from("frame,stamp_s,x_m,y_m,heading_rad,vx_mps,vy_mps,visible_points\n");
    for t in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{}",
            t.frame, t.stamp_s, t.x_m, t.y_m, t.heading_rad, t.vx_mps, t.vy_mps, t.visible_points
        );
    }
    s
}

fn tracks_csv(rows: &[TrackRow]) -> String {
    let mut s = String::from(
        "frame,stamp_s,status,x_m,y_m,heading_rad,psi_rad,vx_mps,vy_mps,yaw_rate_rps,pxx_m2,pxy_m2,pyy_m2,pos_std_m",
    );
    for i in 0..N_RADII {
        let _ = write!(s, ",r{i}_m");
    }
    s.push('\n');
    let f = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    for r in rows {
        let status = match r.status {
            TrackStatus::Tracking => "tracking",
            TrackStatus::Coasting => "coasting",
            TrackStatus::None => "none",
        };
        let _ = write!(
            s,
            "{},{},{status},{},{},{},{},{},{},{},{},{},{},{}",
            r.frame,
            r.stamp_s,
            f(r.x_m),
            f(r.y_m),
            f(r.heading_rad),
            f(r.psi_rad),
            f(r.vx_mps),
            f(r.vy_mps),
            f(r.yaw_rate_rps),
            f(r.pxx_m2),
            f(r.pxy_m2),
            f(r.pyy_m2),
            f(r.pos_std_m)
        );
        for i in 0..N_RADII {
            let _ = write!(s, ",{}", f(r.radii_m.get(i).copied()));
        }
        s.push('\n');
    }
    s
}

fn detections_csv(truth: &[TruthRow], detected_every: usize) -> String {
    let mut s = String::from("frame,stamp_s,detected,cost,points,x_m,y_m,z_m,l1_m,l2_m,l3_m\n");
    for t in truth {
        if t.frame % detected_every == 0 {
            let _ = writeln!(s, "{},{},false,,0,,,,,,", t.frame, t.stamp_s);
        } else {
            let _ = writeln!(
                s,
                "{},{},true,0.4,150,{},{},0.17,0.34,0.33,0.3",
                t.frame,
                t.stamp_s,
                t.x_m + 0.02,
                t.y_m
            );
        }
    }
    s
}

#[test]
fn files_round_trip_through_the_readers() {
    let dir = tempfile::tempdir().unwrap();
    let robot = RobotModel::turtlebot4();
    let truth = circle_truth(8);
    let mut tracks: Vec<TrackRow> = truth
        .iter()
        .map(|t| perfect_track(t, &robot, [1e-4, 1e-5, 2e-4]))
        .collect();
    tracks[0] = TrackRow::none(0, 0.0);
    std::fs::write(dir.path().join("truth.csv"), truth_csv(&truth)).unwrap();
    std::fs::write(dir.path().join("tracks.csv"), tracks_csv(&tracks)).unwrap();
    std::fs::write(dir.path().join("d.csv"), detections_csv(&truth, 4)).unwrap();
    assert_eq!(
        runfiles::read_truth(&dir.path().join("truth.csv")).unwrap(),
        truth
    );
    assert_eq!(
        runfiles::read_tracks(&dir.path().join("tracks.csv")).unwrap(),
        tracks
    );
    let dets = runfiles::read_detections(&dir.path().join("d.csv")).unwrap();
    assert_eq!(dets.len(), 8);
    assert!(!dets[0].detected && dets[0].x_m.is_none() && dets[0].points == Some(0));
    assert!(dets[1].detected && dets[1].l1_m == Some(0.34));
}

#[test]
fn loader_errors_name_the_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("truth.csv");
    let mut text = truth_csv(&circle_truth(3));
    text = text.replacen("\n1,0.1,", "\n1,zero,", 1);
    std::fs::write(&path, &text).unwrap();
    let e = runfiles::read_truth(&path).unwrap_err().to_string();
    assert!(
        e.contains("truth.csv:3:") && e.contains("stamp_s") && e.contains("zero"),
        "{e}"
    );

    std::fs::write(&path, "frame,stamp_s,x_m\n0,0,0\n").unwrap();
    let e = runfiles::read_truth(&path).unwrap_err().to_string();
    assert!(e.contains("truth.csv") && e.contains("`y_m`"), "{e}");

    // A row with too few fields is a CSV error at its line.
    let mut short = truth_csv(&circle_truth(4));
    short.push_str("4,0.4,1\n");
    std::fs::write(&path, short).unwrap();
    let e = runfiles::read_truth(&path).unwrap_err().to_string();
    assert!(e.contains("truth.csv:6:"), "{e}");

    let tracks_path = dir.path().join("tracks.csv");
    let robot = RobotModel::turtlebot4();
    let t = circle_truth(2);
    let rows = vec![
        perfect_track(&t[0], &robot, [1e-4, 0.0, 1e-4]),
        perfect_track(&t[1], &robot, [1e-4, 0.0, 1e-4]),
    ];
    std::fs::write(
        &tracks_path,
        tracks_csv(&rows).replacen("tracking", "lost", 2),
    )
    .unwrap();
    let e = runfiles::read_tracks(&tracks_path).unwrap_err().to_string();
    assert!(
        e.contains("tracks.csv:2:") && e.contains("status") && e.contains("lost"),
        "{e}"
    );
    // An infinite value is rejected as not finite.
    let text = tracks_csv(&rows);
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut fields: Vec<&str> = lines[2].split(',').collect();
    fields[10] = "inf";
    lines[2] = fields.join(",");
    std::fs::write(&tracks_path, lines.join("\n") + "\n").unwrap();
    let e = runfiles::read_tracks(&tracks_path).unwrap_err().to_string();
    assert!(
        e.contains("tracks.csv:3:") && e.contains("pxx_m2") && e.contains("finite"),
        "{e}"
    );

    let e = runfiles::read_truth(&dir.path().join("absent.csv"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("absent.csv"), "{e}");
    let summary = dir.path().join("summary.json");
    std::fs::write(&summary, "{ not json").unwrap();
    let e = runfiles::read_summary(&summary).unwrap_err().to_string();
    assert!(e.contains("summary.json") && e.contains("JSON"), "{e}");
}

// ---- the command ----------------------------------------------------------------------------------

fn startrack(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_startrack"))
        .args(args)
        .output()
        .expect("the binary runs")
}

#[test]
fn eval_command_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let robot = RobotModel::turtlebot4();
    let truth = circle_truth(20);
    let tracks: Vec<TrackRow> = truth
        .iter()
        .map(|t| {
            let mut r = perfect_track(t, &robot, [0.01, 0.0, 0.01]);
            r.y_m = r.y_m.map(|y| y - 0.1);
            r
        })
        .collect();
    std::fs::write(p("truth.csv"), truth_csv(&truth)).unwrap();
    std::fs::write(p("tracks.csv"), tracks_csv(&tracks)).unwrap();
    std::fs::write(p("detections.csv"), detections_csv(&truth, 5)).unwrap();
    std::fs::write(
        p("summary.json"),
        r#"{"frames": 20, "latency_ms": {"detect": {"median": 1.2, "p95": 2.0},
            "total": {"median": 1.5, "p95": 2.5}}}"#,
    )
    .unwrap();
    let out = startrack(&[
        "eval",
        "--truth",
        &p("truth.csv"),
        "--tracks",
        &p("tracks.csv"),
        "--detections",
        &p("detections.csv"),
        "--summary",
        &p("summary.json"),
        "--json",
        &p("metrics.json"),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("shipped TurtleBot 4"), "{stdout}");
    assert!(
        stdout.contains("position RMSE:        10.00 cm"),
        "{stdout}"
    );
    assert!(stdout.contains("detection rate:       80.0 %"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p("metrics.json")).unwrap()).unwrap();
    assert!((json["position_rmse_m"].as_f64().unwrap() - 0.1).abs() < 1e-9);
    assert_eq!(json["detection_rate"].as_f64(), Some(0.8));
    assert_eq!(json["detected_fraction"].as_f64(), Some(0.8));
    assert_eq!(json["false_detections"].as_u64(), Some(0));
    assert_eq!(json["ms_per_frame"].as_f64(), Some(1.5));
    assert_eq!(json["latency_ms"]["detect"]["p95"].as_f64(), Some(2.0));
    assert!((json["mean_nees"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    let iou_tb = json["mean_iou"].as_f64().unwrap();

    // scenario.toml beside the truth names another robot: a larger disc gives another IoU.
    std::fs::write(
        p("disc.urdf"),
        r#"<robot name="disc"><link name="base"><collision>
           <geometry><cylinder radius="0.3" length="0.2"/></geometry></collision></link></robot>"#,
    )
    .unwrap();
    std::fs::write(p("scenario.toml"), "robot_urdf = \"disc.urdf\"\n").unwrap();
    let out = startrack(&[
        "eval",
        "--truth",
        &p("truth.csv"),
        "--tracks",
        &p("tracks.csv"),
        "--json",
        &p("m2.json"),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("robot: disc") && stdout.contains("scenario.toml"),
        "{stdout}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p("m2.json")).unwrap()).unwrap();
    let iou_disc = json["mean_iou"].as_f64().unwrap();
    assert!(iou_disc < iou_tb - 0.1, "{iou_disc} vs {iou_tb}");
    assert!(json["detection_rate"].is_null());

    // --robot wins over scenario.toml; a scenario naming a missing URDF is an error naming both.
    std::fs::write(p("tb4.urdf"), startrack::internals::robot::TURTLEBOT4_URDF).unwrap();
    let out = startrack(&[
        "eval",
        "--truth",
        &p("truth.csv"),
        "--tracks",
        &p("tracks.csv"),
        "--robot",
        &p("tb4.urdf"),
        "--json",
        &p("m3.json"),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p("m3.json")).unwrap()).unwrap();
    assert!((json["mean_iou"].as_f64().unwrap() - iou_tb).abs() < 1e-12);
    std::fs::write(p("scenario.toml"), "[robot]\nurdf = \"gone.urdf\"\n").unwrap();
    let out = startrack(&[
        "eval",
        "--truth",
        &p("truth.csv"),
        "--tracks",
        &p("tracks.csv"),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("gone.urdf") && stderr.contains("scenario.toml"),
        "{stderr}"
    );

    std::fs::remove_file(p("scenario.toml")).unwrap();

    // Errors: one line naming the file, non-zero exit.
    std::fs::write(p("bad.csv"), "frame,stamp_s\n0,0\n").unwrap();
    let out = startrack(&[
        "eval",
        "--truth",
        &p("truth.csv"),
        "--tracks",
        &p("bad.csv"),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("bad.csv") && stderr.contains("status"),
        "{stderr}"
    );
}

// ---- plots ----------------------------------------------------------------------------------------

fn parse_svg(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    roxmltree::Document::parse(&text).expect("well-formed SVG");
    text
}

fn count(doc: &roxmltree::Document, tag: &str, attrs: &[(&str, &str)]) -> usize {
    doc.descendants()
        .filter(|n| n.has_tag_name(tag))
        .filter(|n| attrs.iter().all(|(k, v)| n.attribute(*k) == Some(*v)))
        .count()
}

fn texts(doc: &roxmltree::Document) -> Vec<String> {
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().map(|t| t.trim().to_string()))
        .collect()
}

#[test]
fn tracking_figure_is_well_formed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tracks.svg");
    let robot = RobotModel::turtlebot4();
    let truth = circle_truth(40);
    let tracks: Vec<TrackRow> = truth
        .iter()
        .map(|t| {
            let mut r = perfect_track(t, &robot, [1e-4, 0.0, 1e-4]);
            r.x_m = r.x_m.map(|x| x + 0.01);
            r
        })
        .collect();
    let shown = plot::representative_frames(&tracks, 4);
    assert_eq!(shown, vec![5, 15, 25, 35]);
    let points: Vec<Vec<[f64; 2]>> = truth
        .iter()
        .map(|t| {
            (0..12)
                .map(|k| {
                    let a = TAU * k as f64 / 12.0;
                    [t.x_m + 0.17 * a.cos(), t.y_m + 0.17 * a.sin()]
                })
                .collect()
        })
        .collect();
    let measurements: Vec<FramePoints> = points
        .iter()
        .enumerate()
        .map(|(frame, p)| FramePoints { frame, points_m: p })
        .collect();
    plot::plot_tracking(
        &path,
        &TrackingFigure {
            title: "Cube 1, turn",
            truth: &truth,
            tracks: &tracks,
            measurements: &measurements,
            robot: &robot,
            show_frames: &[],
            contour: Default::default(),
        },
    )
    .unwrap();
    let text = parse_svg(&path);
    let doc = roxmltree::Document::parse(&text).unwrap();
    // 4 frames × 12 measurement circles + 1 in the legend; 4 centre dots + 1 in the legend.
    assert_eq!(
        count(&doc, "circle", &[("stroke", "#000000"), ("fill", "none")]),
        49
    );
    assert_eq!(count(&doc, "circle", &[("fill", "#0000FF")]), 5);
    let labels = texts(&doc);
    for needle in [
        "Cube 1, turn",
        "x (m), floor frame",
        "y (m)",
        "measurements",
        "true footprint",
    ] {
        assert!(
            labels.iter().any(|l| l == needle),
            "{needle} not in {labels:?}"
        );
    }
    // Dashed shapes are many short blue polylines; the paths are single polylines.
    assert!(count(&doc, "polyline", &[("stroke", "#0000FF")]) > 4 * 10);
    assert!(count(&doc, "polyline", &[("stroke", "#828282")]) >= 1);
    assert!(text.len() < 2_000_000);
}

#[test]
fn detection_figure_is_small_and_well_formed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("detection.svg");
    // 300k background points over a 6 m × 6 m floor and walls, 3k robot points.
    let mut background = Vec::new();
    for i in 0..300_000u32 {
        let u = (i as f32 * 0.618_034) % 1.0;
        let v = (i as f32 * 0.754_877_7) % 1.0;
        background.push(if i % 3 == 0 {
            [6.0 * u, 3.0, 2.5 * v]
        } else {
            [6.0 * u, 6.0 * v - 3.0, 0.0]
        });
    }
    let robot: Vec<[f32; 3]> = (0..3000)
        .map(|i| {
            let a = i as f32 * 0.01;
            [
                2.0 + 0.17 * a.cos(),
                0.17 * a.sin(),
                0.35 * ((i % 100) as f32 / 100.0),
            ]
        })
        .collect();
    let fig = DetectionFigure::new("D435i, frame 10", &background, &robot);
    plot::plot_detection(&path, &fig).unwrap();
    let text = parse_svg(&path);
    assert!(text.len() < 2_000_000, "{} bytes", text.len());
    let doc = roxmltree::Document::parse(&text).unwrap();
    let grey = count(&doc, "circle", &[("fill", "#969696")]);
    let blue = count(&doc, "circle", &[("fill", "#0000FF")]);
    // Two panels, each capped, plus one legend marker each.
    assert!(grey > 2 * 1000 && grey <= 2 * (7000 + 1), "{grey}");
    assert!(blue > 2 * 100 && blue <= 2 * (2000 + 1), "{blue}");
    let labels = texts(&doc);
    for needle in [
        "from above",
        "from the sensor",
        "x (m), forward",
        "z (m), height above the floor",
    ] {
        assert!(
            labels.iter().any(|l| l == needle),
            "{needle} not in {labels:?}"
        );
    }
    assert!(
        labels.iter().any(|l| l.contains("300000 points")),
        "{labels:?}"
    );

    // Empty clouds still make a valid figure.
    plot::plot_detection(&path, &DetectionFigure::new("empty", &[], &[])).unwrap();
    parse_svg(&path);
}

#[test]
fn error_figure_is_well_formed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("errors.svg");
    let robot = RobotModel::turtlebot4();
    let truth = circle_truth(30);
    let mut tracks: Vec<TrackRow> = truth
        .iter()
        .map(|t| {
            let mut r = perfect_track(t, &robot, [1e-4, 0.0, 1e-4]);
            r.x_m = r.x_m.map(|x| x + 0.002 * t.frame as f64);
            r
        })
        .collect();
    tracks[10] = TrackRow::none(10, truth[10].stamp_s); // a gap splits the lines
    let series = eval::frame_errors(&truth, &tracks, &robot, &EvalOptions::default()).unwrap();
    plot::plot_errors(&path, "Cube 1, straight", &series).unwrap();
    let text = parse_svg(&path);
    let doc = roxmltree::Document::parse(&text).unwrap();
    assert_eq!(count(&doc, "polyline", &[("stroke", "#C82828")]), 2);
    assert_eq!(count(&doc, "polyline", &[("stroke", "#0000FF")]), 2);
    let labels = texts(&doc);
    for needle in [
        "position error (cm)",
        "IoU with the true footprint",
        "time (s)",
        "Cube 1, straight",
    ] {
        assert!(
            labels.iter().any(|l| l == needle),
            "{needle} not in {labels:?}"
        );
    }
    plot::plot_errors(&path, "empty", &[]).unwrap();
    parse_svg(&path);
}
