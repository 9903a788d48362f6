//! Measures detection and tracking quality on the simulated runs (the four runs in parallel) through
//! the library pipeline (`startrack::experiment::run_simulated`), evaluated by `startrack::eval`. Env: SENSOR, TRAJ, SEED, PAPER (start from the paper's settings), EPS, MINPTS, N,
//! REFIT, SIGMA_M, SEL (lowest_cost|near_track), GATE, CMIN (target.min_points), HMIN, HMAX, CGATE,
//! MAXPTS, LMIN (target.min_length_m), HCAP (ground.max_height_m), JSTART, MAXCOST, PPRIOR (paper f_p),
//! URDF, VERBOSE (the frames where the robot was missed). The preset comments in src/config.rs cite its figures; run it with
//! `cargo run --release --example measure` (add e.g. `PAPER=true` or `SEED=1` in front).
use rayon::prelude::*;
use startrack::config::{Config, Selection};
use startrack::detect::Candidate;
use startrack::experiment::run_simulated;
use startrack::io::truth::TruthRow;
use startrack::pipeline::FrameOutput;
use startrack::sim::{Scenario, Trajectory};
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
    let sensors: Vec<Sensor> = match std::env::var("SENSOR").ok() {
        Some(s) => vec![s.parse().expect("SENSOR: cube1 or d435i")],
        None => Sensor::ALL.to_vec(),
    };
    let trajs: Vec<Trajectory> = match std::env::var("TRAJ").ok() {
        Some(t) => vec![Trajectory::preset(&t).expect("TRAJ: straight or turn")],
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
            let scenario = Scenario {
                seed,
                ..Scenario::preset(*sensor, traj.clone())
            };
            let mut log = String::new();
            let run = run_simulated(&scenario, &config, &robot, |out, t| {
                if verbose {
                    log += &missed_frame(out, t, *sensor, &traj.name);
                }
            })
            .expect("the scenario runs");
            let m = &run.metrics;
            format!(
                "{log}{sensor} {:8} frames {:3} det-rate {:5.1}% ({}/{}) false {:3} rmse {:.4} iou {:.3} nees {:.2} radial {:.4} track {} plane d {:.3}",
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
                run.ground_plane.map_or(f64::NAN, |p| p[3]),
            )
        })
        .collect();
    for l in lines {
        println!("{l}");
    }
}

/// A line for a frame whose robot (≥ 50 visible points) was not found within 0.25 m: the chosen
/// cluster and the candidates near the truth.
fn missed_frame(out: &FrameOutput, t: &TruthRow, sensor: Sensor, trajectory: &str) -> String {
    let dist = |c: &Candidate| (c.center_floor.x - t.x_m).hypot(c.center_floor.y - t.y_m);
    let found = out.robot_candidate();
    if t.visible_points < 50 || found.is_some_and(|x| dist(x) < 0.25) {
        return String::new();
    }
    let describe = |c: &Candidate| {
        format!(
            "[{} pts {:.2}x{:.2}x{:.2} J {:.2} d {:.2} at ({:.2},{:.2},{:.2})]",
            c.points,
            c.obb.edges_m[0],
            c.obb.edges_m[1],
            c.obb.edges_m[2],
            c.cost,
            dist(c),
            c.center_floor.x,
            c.center_floor.y,
            c.center_floor.z
        )
    };
    let near: Vec<String> = out
        .detection
        .candidates
        .iter()
        .filter(|c| dist(c) < 0.4)
        .map(describe)
        .collect();
    format!(
        "  {sensor} {trajectory} f{} truth ({:.2},{:.2}) visible {} chosen {:?} near {:?}\n",
        t.frame,
        t.x_m,
        t.y_m,
        t.visible_points,
        found.map(describe),
        near
    )
}
