//! Evaluation cost: `evaluate` on a 1000-frame run with detections (contour IoU through geo's
//! BooleanOps dominates), and one IoU of a 360-vertex contour against the 64-segment footprint.

use std::f64::consts::TAU;

use criterion::{Criterion, criterion_group, criterion_main};
use startrack::RobotModel;
use startrack::TrackStatus;
use startrack::eval::{self, EvalOptions};
use startrack::internals::eval::shape;
use startrack::runfiles::{DetectionRow, TrackRow, TruthRow};

fn run(frames: usize) -> (Vec<TruthRow>, Vec<TrackRow>, Vec<DetectionRow>) {
    let truth: Vec<TruthRow> = (0..frames)
        .map(|k| {
            let t = k as f64 / 30.0;
            TruthRow {
                frame: k,
                stamp_s: t,
                x_m: 1.0 + 0.2 * t,
                y_m: 0.1 * t.sin(),
                heading_rad: 0.1,
                vx_mps: 0.2,
                vy_mps: 0.1 * t.cos(),
                visible_points: 500,
                robot_id: 0,
            }
        })
        .collect();
    let tracks = truth
        .iter()
        .map(|t| {
            let mut r = TrackRow::none(t.frame, t.stamp_s);
            r.status = TrackStatus::Tracking;
            (r.x_m, r.y_m, r.psi_rad, r.heading_rad) =
                (Some(t.x_m + 0.01), Some(t.y_m), Some(0.2), Some(0.1));
            (r.vx_mps, r.vy_mps) = (Some(0.2), Some(0.0));
            (r.pxx_m2, r.pxy_m2, r.pyy_m2) = (Some(1e-4), Some(0.0), Some(1e-4));
            r.radii_m = (0..10)
                .map(|i| 0.17 + 0.005 * (TAU * i as f64 / 10.0).cos())
                .collect();
            r
        })
        .collect();
    let detections = truth
        .iter()
        .map(|t| DetectionRow {
            frame: t.frame,
            stamp_s: t.stamp_s,
            detected: true,
            cost: Some(0.3),
            points: Some(500),
            x_m: Some(t.x_m),
            y_m: Some(t.y_m),
            z_m: Some(0.17),
            l1_m: Some(0.34),
            l2_m: Some(0.34),
            l3_m: Some(0.3),
        })
        .collect();
    (truth, tracks, detections)
}

fn bench(c: &mut Criterion) {
    let robot = RobotModel::turtlebot4();
    let (truth, tracks, detections) = run(1000);
    let options = EvalOptions::default();
    c.bench_function("evaluate_1000_frames", |b| {
        b.iter(|| {
            eval::evaluate(&truth, &tracks, Some(&detections), &robot, &options)
                .expect("consistent run")
        })
    });
    let fp = shape::posed_polygon(&robot.footprint(64), [1.0, 0.0], 0.1);
    let est = shape::contour_polygon([1.01, 0.0], 0.2, &tracks[0].radii_m, options.contour, 360)
        .expect("radii");
    c.bench_function("iou_360_vs_footprint", |b| b.iter(|| shape::iou(&est, &fp)));
}

criterion_group!(benches, bench);
criterion_main!(benches);
