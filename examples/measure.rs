//! Measures detection and tracking quality on the simulated runs (the four runs in parallel), evaluated by
//! `startrack::eval`. Env: SENSOR, TRAJ, SEED, PAPER (start from the paper's settings), EPS, MINPTS, N,
//! REFIT, SIGMA_M, SEL (lowest_cost|near_track), GATE, CMIN (target.min_points), HMIN, HMAX, CGATE,
//! MAXPTS, LMIN (target.min_length_m), HCAP (ground.max_height_m), JSTART, MAXCOST, PPRIOR (paper f_p),
//! URDF, DUMP (frame), VERBOSE. The preset comments in src/config.rs cite its figures; run it with
//! `cargo run --release --example measure` (add e.g. `PAPER=true` or `SEED=1` in front).
use std::path::Path;

use rayon::prelude::*;
use startrack::config::{Config, Selection};
use startrack::detect::{DetectHint, Detector};
use startrack::eval::{self, EvalOptions};
use startrack::io::detections::DetectionsWriter;
use startrack::io::tracks::TracksWriter;
use startrack::sim::{self, Scenario, Trajectory};
use startrack::track::Tracker;
use startrack::{RobotModel, Sensor};

fn env<T: std::str::FromStr>(k: &str) -> Option<T> {
    std::env::var(k).ok().and_then(|v| v.parse().ok())
}

fn config_for(sensor: Sensor) -> Config {
    let mut c = if env::<bool>("PAPER").unwrap_or(false) {
        Config::paper(sensor)
    } else {
        Config::preset(sensor)
    };
    if let Some(e) = env("EPS") {
        c.cluster.eps_m = e;
    }
    if let Some(e) = env("MINPTS") {
        c.cluster.min_points = e;
    }
    if let Some(e) = env("N") {
        c.ground.sample_size = e;
    }
    if let Some(e) = env("REFIT") {
        c.ground.refit_iterations = e;
    }
    if let Some(e) = env("SIGMA_M") {
        c.tracker.sigma_m_m = e;
    }
    if let Some(e) = env::<String>("SEL") {
        c.target.selection = if e == "near_track" {
            Selection::NearTrack
        } else {
            Selection::LowestCost
        };
    }
    if env::<bool>("URDF").unwrap_or(false) {
        c.target.urdf = Some(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/turtlebot4.urdf").into());
    }
    if let Some(e) = env("GATE") {
        c.target.gate_m = e;
    }
    if env::<bool>("PPRIOR").unwrap_or(false) {
        c.target.features = startrack::config::TargetConfig::default().features;
    }
    if let Some(e) = env("MAXCOST") {
        c.target.max_cost = e;
    }
    if let Some(e) = env("JSTART") {
        c.target.start_max_cost = Some(e);
    }
    if let Some(e) = env("HCAP") {
        c.ground.max_height_m = Some(e);
    }
    if let Some(e) = env("REMOVE") {
        c.ground.remove_m = e;
    }
    if let Some(e) = env("LMIN") {
        c.target.min_length_m = e;
    }
    if let Some(e) = env("CMIN") {
        c.target.min_points = e;
    }
    if let Some(e) = env("HMIN") {
        c.tracker.contour.min_height_m = e;
    }
    if let Some(e) = env("HMAX") {
        c.tracker.contour.max_height_m = e;
    }
    if let Some(e) = env("CGATE") {
        c.tracker.contour.gate_m = e;
    }
    if let Some(e) = env("MAXPTS") {
        c.tracker.contour.max_points = e;
    }
    c
}

fn main() {
    let robot = RobotModel::turtlebot4();
    if env::<bool>("PRIOR").unwrap_or(false) {
        println!("urdf prior {:?} edges", robot.prior_features());
    }
    let sensors: Vec<Sensor> = match std::env::var("SENSOR").ok() {
        Some(s) => vec![s.parse().unwrap()],
        None => Sensor::ALL.to_vec(),
    };
    let trajs: Vec<Trajectory> = match std::env::var("TRAJ").ok() {
        Some(t) => vec![Trajectory::preset(&t).unwrap()],
        None => vec![Trajectory::straight(), Trajectory::turn()],
    };
    let verbose: bool = env("VERBOSE").unwrap_or(false);
    let seed: u64 = env("SEED").unwrap_or(0);
    let runs: Vec<(Sensor, Trajectory)> = sensors
        .iter()
        .flat_map(|s| trajs.iter().map(move |t| (*s, t.clone())))
        .collect();
    let lines: Vec<String> = runs
        .par_iter()
        .map(|(sensor, traj)| {
            let config = config_for(*sensor);
            let scen = Scenario {
                seed,
                ..Scenario::preset(*sensor, traj.clone())
            };
            let mut det: Option<Detector> = None;
            let mut tracker = Tracker::new(&config.tracker, &robot).unwrap();
            let (mut truth, mut tbuf, mut dbuf) = (Vec::new(), Vec::new(), Vec::new());
            let mut log = String::new();
            let mut t_det = 0.0;
            {
                let mut tw = TracksWriter::new(&mut tbuf, config.tracker.test_angles).unwrap();
                let mut dw = DetectionsWriter::new(&mut dbuf, Path::new("mem")).unwrap();
                for (frame, t) in sim::run(&scen).unwrap() {
                    if det.is_none() {
                        det = Some(Detector::new(&config, &frame.cloud).unwrap());
                    }
                    let d = det.as_mut().unwrap();
                    let hint = DetectHint::predicted(&tracker, frame.stamp_s);
                    let t1 = std::time::Instant::now();
                    let fd = d.detect_near(&frame.cloud, hint.as_ref());
                    t_det += t1.elapsed().as_secs_f64();
                    let dist = |c: &startrack::detect::Candidate| {
                        (c.center_floor.x - t.x_m).hypot(c.center_floor.y - t.y_m)
                    };
                    let ok = fd.detection.as_ref().is_some_and(|x| dist(&x.robot) < 0.25);
                    if verbose && !ok && t.visible_points >= 50 {
                        let robot_c: Vec<_> = fd
                            .candidates
                            .iter()
                            .filter(|c| dist(c) < 0.4)
                            .map(|c| {
                                format!(
                                    "[{} pts {:.2}x{:.2}x{:.2} J {:.2} d {:.2} at ({:.2},{:.2},{:.2})]",
                                    c.points, c.obb.edges_m[0], c.obb.edges_m[1], c.obb.edges_m[2], c.cost, dist(c), c.center_floor.x, c.center_floor.y, c.center_floor.z
                                )
                            })
                            .collect();
                        let chosen = fd.detection.as_ref().map(|x| {
                            let c = &x.robot;
                            format!(
                                "({:.2},{:.2}) {:.2}x{:.2}x{:.2} J {:.2} {} pts",
                                c.center_floor.x, c.center_floor.y, c.obb.edges_m[0], c.obb.edges_m[1], c.obb.edges_m[2], c.cost, c.points
                            )
                        });
                        log += &format!(
                            "  {sensor} {} f{} t=({:.2},{:.2}) vis {} hint {:?} chosen {:?} near {:?}\n",
                            traj.name, t.frame, t.x_m, t.y_m, t.visible_points, hint.map(|h| h.center_floor_m), chosen, robot_c
                        );
                    }
                    let floor = *d.floor();
                    if env::<usize>("DUMP") == Some(t.frame) {
                        let mut grid = std::collections::BTreeMap::new();
                        for p in &frame.cloud.points {
                            let q = floor.to_floor(&nalgebra::Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64));
                            if (q.x - t.x_m).abs() < 0.6 && (q.y - t.y_m).abs() < 0.6 && q.z > config.ground.remove_m {
                                let k = (((q.y - t.y_m) / 0.05).floor() as i64, ((q.x - t.x_m) / 0.05).floor() as i64);
                                let e = grid.entry(k).or_insert((0usize, 0.0f64, 9.0f64));
                                e.0 += 1; e.1 = e.1.max(q.z); e.2 = e.2.min(q.z);
                            }
                        }
                        for iy in (-12..12).rev() {
                            let row: String = (-12..12).map(|ix| match grid.get(&(iy, ix)) { None => " .  ".to_string(), Some(e) => format!("{:2}{:02}", (e.2 * 10.0) as i64, ((e.1 * 100.0) as i64).min(99)) }).collect();
                            log += &format!("y{:+.2} {row}\n", t.y_m + iy as f64 * 0.05);
                        }
                    }
                    let contour = fd.detection.as_ref().map(|x| tracker.contour(x, &floor, frame.stamp_s));
                    let out = tracker
                        .step(t.frame, frame.stamp_s, contour.as_ref().map(|c| c.points.as_slice()))
                        .unwrap();
                    tw.write(&out).unwrap();
                    dw.write_row(t.frame, frame.stamp_s, fd.detection.as_ref()).unwrap();
                    truth.push(t);
                }
                tw.flush().unwrap();
                dw.finish().unwrap();
            }
            let tracks = eval::load::read_tracks_from(&tbuf[..], Path::new("mem")).unwrap();
            let dets = eval::load::read_detections_from(&dbuf[..], Path::new("mem")).unwrap();
            let m = eval::evaluate(&truth, &tracks, Some(&dets), &robot, &EvalOptions::default()).unwrap();
            let plane = det.as_ref().unwrap().plane().coefficients();
            format!(
                "{log}{sensor} {:8} frames {:3} det-rate {:5.1}% ({}/{}) false {:3} rmse {:.4} iou {:.3} nees {:.2} radial {:.4} track {} det {:.2} ms/frame plane d {:.3}",
                traj.name,
                m.frames,
                100.0 * m.detection_rate.unwrap_or(0.0),
                m.detected_visible_frames.unwrap_or(0),
                m.visible_frames,
                m.false_detections.unwrap_or(0),
                m.position_rmse_m.unwrap_or(f64::NAN),
                m.mean_iou.unwrap_or(f64::NAN),
                m.mean_nees.unwrap_or(f64::NAN),
                m.radial_rmse_m.unwrap_or(f64::NAN),
                m.track_frames,
                1e3 * t_det / m.frames as f64,
                plane[3],
            )
        })
        .collect();
    for l in lines {
        println!("{l}");
    }
}
