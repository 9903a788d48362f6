//! Measures detection and tracking quality on the simulated runs (the four runs in parallel) through
//! the library pipeline (`startrack::experiment::run_simulated`), evaluated by `startrack::eval`. Env: SENSOR, TRAJ, SEED, SEEDS
//! (a range `0-9` or a list `0,3,5`: every run on each seed, then the aggregate per sensor and
//! trajectory), PAPER (start from the paper's settings), EPS, MINPTS, N, ITER (ground.max_iterations),
//! REFIT, SIGMA_M, DESKEW (tracker.contour.deskew), SIGMA_PSI, SIGMA_C, FORGET, SIGMA_F, SIGMA_R, MOTION (cv|ct), CMIN (target.min_points), HMIN, HMAX, CGATE,
//! MAXPTS, LMIN (target.min_length_m), HCAP (ground.max_height_m), MAXCOST, PPRIOR (paper f_p),
//! VIEWS (true|false: `target.views`), LIMITS (config|robot: `target.limits`), CUTBAND, CUTR (`ground.cut_band_m`, `ground.cut_radius_m`),
//! MARGIN, CENTRE_STD (`tracker.manager.speed_margin_m`, `centre_std_m`), SHAPE (known|learn: `tracker.shape`; with `learn`, also the learnt shape's figures after the
//! trajectory's last turn, `startrack::eval::learnt_shape`), TRAJ (straight, turn, corner),
//! URDF, ROBOT (a URDF driven as the robot: the scenario's robot, `target.urdf` and the tracker's and
//! evaluator's model), SIM_ROBOT (a URDF the simulator drives while the tracker keeps its description),
//! AS_BUILT (false: the simulated robot is exactly its URDF; default true, a per-seed as-built outline,
//! `sim::AsBuilt`), BUILT_SIGMA_F, BUILT_SIGMA_R (the as-built prior's σ_f, σ_r), BUILD_SEED (one
//! robot, that seed's build, for every noise seed),
//! RATE (the D435i's frame rate in Hz), RANDOM (the random scene of each seed instead of the
//! demo scene's two paths), VERBOSE (the frames where the robot was missed, each with its cause, and the counts by cause in the aggregate), NEES (the position NEES along and across the
//! sensor ray, by track phase), FILLS (every measured candidate's fill, `src/detect/silhouette.rs`),
//! EPS_MODE (fixed|range: `cluster.eps`), BANDS (the detection rate by 0.5 m band of the robot's
//! horizontal range, 1–5 m, over the runs), STAGES (for each frame whose robot shows ≥ 50 points but
//! gives no candidate within 0.4 m, where its points went: `Detector::detect_traced`, on a
//! detector-only pass), HIDDEN (the robot's share in view: its points in each frame over its points
//! in the same frame cast without the scene's objects and people; the detection rate by quarter of
//! that share under the aggregate, and with VERBOSE the share of each missed frame), TRAJ=far (a
//! straight path away from the sensor's line of sight, from 5.3 m to 1.1 m in the demo scene, with the operation area widened to 5.7 m ahead). The preset comments in src/config.rs cite its figures; run it with
//! `cargo run --release --example measure` (add e.g. `PAPER=true` or `SEED=1` in front).
use rayon::prelude::*;
use startrack::Candidate;
use startrack::FrameOutput;
use startrack::experiment::run_simulated;
use startrack::runfiles::TruthRow;
use startrack::sim::{Scenario, Trajectory};
use startrack::{Config, LimitSource};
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
    if let Some(e) = env::<bool>("VIEWS") {
        c.target.views = e;
    }
    if let Some(e) = env::<String>("LIMITS") {
        c.target.limits = if e == "config" {
            LimitSource::Config
        } else {
            LimitSource::Robot
        };
    }
    if let Some(e) = env("CUTBAND") {
        c.ground.cut_band_m = Some(e);
    }
    if let Some(e) = env("CUTR") {
        c.ground.cut_radius_m = Some(e);
    }
    if let Some(e) = env("EPS") {
        c.cluster.eps_m = e;
    }
    if let Some(e) = env::<String>("EPS_MODE") {
        c.cluster.eps = match e.as_str() {
            "range" => startrack::EpsMode::Range,
            "fixed" => startrack::EpsMode::Fixed,
            other => panic!("EPS_MODE: fixed or range, got {other}"),
        };
    }
    if let Some(e) = env("MINPTS") {
        c.cluster.min_points = e;
    }
    if let Some(e) = env("ITER") {
        c.ground.max_iterations = e;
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
    if let Some(e) = env("DESKEW") {
        c.tracker.contour.deskew = e;
    }
    if let Some(e) = env("SIGMA_PSI") {
        c.tracker.sigma_psi = e;
    }
    if let Some(e) = env("FORGET") {
        c.tracker.forgetting_per_s = e;
    }
    if let Some(e) = env("SIGMA_F") {
        c.tracker.sigma_f_m = e;
    }
    if let Some(e) = env("SIGMA_R") {
        c.tracker.sigma_r_m = e;
    }
    if let Some(e) = env("SIGMA_C") {
        c.tracker.sigma_c = e;
    }
    if let Some(e) = env::<String>("MOTION") {
        c.tracker.motion = if e == "cv" {
            startrack::Motion::ConstantVelocity
        } else {
            startrack::Motion::CoordinatedTurn
        };
    }
    if let Some(e) = env("MARGIN") {
        c.tracker.manager.speed_margin_m = e;
    }
    if let Some(e) = env("CENTRE_STD") {
        c.tracker.manager.centre_std_m = e;
    }
    if let Some(e) = env::<String>("SHAPE") {
        c.tracker.shape = if e == "learn" {
            startrack::ShapeKnowledge::Learn
        } else {
            startrack::ShapeKnowledge::Known
        };
    }
    if env::<bool>("URDF").unwrap_or(false) {
        c.target.urdf = Some(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/turtlebot4.urdf").into());
    }
    if env::<bool>("PPRIOR").unwrap_or(false) {
        c.target.features = startrack::TargetConfig::default().features;
    }
    if let Some(e) = env("MAXCOST") {
        c.target.max_cost = e;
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
    let robot_urdf: Option<std::path::PathBuf> = std::env::var("ROBOT").ok().map(Into::into);
    let robot = match &robot_urdf {
        Some(p) => RobotModel::from_urdf_file(p).expect("ROBOT: a URDF"),
        None => RobotModel::turtlebot4(),
    };
    let sensors: Vec<Sensor> = match std::env::var("SENSOR").ok() {
        Some(s) => vec![s.parse().expect("SENSOR: cube1 or d435i")],
        None => Sensor::ALL.to_vec(),
    };
    let random: bool = env("RANDOM").unwrap_or(false);
    let trajs: Vec<Trajectory> = match std::env::var("TRAJ").ok() {
        _ if random => vec![Trajectory {
            name: "random".into(),
            ..Trajectory::straight()
        }],
        Some(t) if t == "far" => vec![far_path()],
        Some(t) => vec![Trajectory::preset(&t).expect("TRAJ: straight, turn, corner or far")],
        None => vec![Trajectory::straight(), Trajectory::turn()],
    };
    let verbose: bool = env("VERBOSE").unwrap_or(false);
    let bands: bool = env("BANDS").unwrap_or(false);
    let stages: bool = env("STAGES").unwrap_or(false);
    let hidden: bool = env("HIDDEN").unwrap_or(false);
    let fills: bool = env("FILLS").unwrap_or(false);
    let seeds: Vec<u64> = match std::env::var("SEEDS").ok() {
        Some(s) => parse_seeds(&s),
        None => vec![env("SEED").unwrap_or(0)],
    };
    let runs: Vec<(Sensor, Trajectory, u64)> = sensors
        .iter()
        .flat_map(|s| trajs.iter().map(move |t| (*s, t.clone())))
        .flat_map(|(s, t)| seeds.iter().map(move |&seed| (s, t.clone(), seed)))
        .collect();
    let results: Vec<(String, Tally)> = runs
        .par_iter()
        .map(|(sensor, traj, seed)| {
            let seed = *seed;
            let mut config = config_for(*sensor);
            let mut scenario = Scenario {
                seed,
                ..Scenario::preset(*sensor, traj.clone())
            };
            if random {
                let scene = startrack::sim::random_scene(*sensor, seed).expect("a random scene");
                scenario = scene.scenario;
                config.area = scene.config.area;
                config.ground.initial_plane = scene.config.ground.initial_plane;
            }
            if traj.name == "far" {
                // A user widens the operation area to where the robot drives: 5.7 m ahead.
                match sensor {
                    Sensor::Cube1 => config.area.max_m[1] = 5.7,
                    Sensor::D435i => config.area.max_m[2] = 5.7,
                }
            }
            if let Some(r) = env("RATE") {
                scenario.stereo.rate_hz = r;
            }
            if let Some(p) = &robot_urdf {
                scenario.robot.name = robot.name.clone();
                scenario.robot.urdf = Some(p.clone());
                config.target.urdf = Some(p.clone());
            }
            // The robot the simulator drives, when it differs from its description.
            if let Ok(p) = std::env::var("SIM_ROBOT") {
                scenario.robot.urdf = Some(p.into());
            }
            if !env::<bool>("AS_BUILT").unwrap_or(true) {
                scenario.robot.as_built = None;
            }
            if let Some(b) = &mut scenario.robot.as_built {
                if let Some(v) = env("BUILT_SIGMA_F") {
                    b.sigma_f_m = v;
                }
                if let Some(v) = env("BUILT_SIGMA_R") {
                    b.sigma_r_m = v;
                }
                if let Some(v) = env("BUILD_SEED") {
                    b.seed = Some(v);
                }
            }
            let mut log = String::new();
            if stages {
                log += &stage_traces(&scenario, &config, *sensor, &traj.name, seed);
            }
            let mut causes = std::collections::BTreeMap::new();
            let mut band_counts = [[0usize; 2]; BANDS];
            let mut share_counts = [[0usize; 2]; SHARES];
            // The same run without the objects and people that may hide the robot.
            let unhidden = hidden.then(|| {
                let mut bare = scenario.clone();
                bare.scene.objects.clear();
                bare.people.clear();
                startrack::sim::Simulator::new(&bare).expect("the scenario runs without clutter")
            });
            let run = run_simulated(&scenario, &config, &robot, |out, t| {
                let share = unhidden.as_ref().map(|bare| {
                    let all = bare.frame_all(t.frame).1[0].visible_points;
                    t.visible_points as f64 / all.max(1) as f64
                });
                if t.visible_points >= 50
                    && let Some(q) = share
                {
                    let b = ((q * SHARES as f64).floor() as usize).min(SHARES - 1);
                    share_counts[b][0] += 1;
                    share_counts[b][1] += usize::from(out.robot_candidate().is_some_and(|c| {
                        (c.center_floor.x - t.x_m).hypot(c.center_floor.y - t.y_m) <= 0.25
                    }));
                }
                if t.visible_points >= 50
                    && let Some(b) = band_of(t)
                {
                    band_counts[b][0] += 1;
                    band_counts[b][1] += usize::from(out.robot_candidate().is_some_and(|c| {
                        (c.center_floor.x - t.x_m).hypot(c.center_floor.y - t.y_m) <= 0.25
                    }));
                }
                if verbose
                    && let Some((line, cause)) =
                        missed_frame(out, t, *sensor, &traj.name, config.target.max_cost)
                {
                    match share {
                        Some(q) => {
                            log += &format!("{} in view {:.0} %\n", line.trim_end(), 100.0 * q)
                        }
                        None => log += &line,
                    }
                    *causes.entry(cause).or_insert(0) += 1;
                }
                if fills {
                    for c in &out.detection.candidates {
                        if let Some(f) = c.fill {
                            let d = (c.center_floor.x - t.x_m).hypot(c.center_floor.y - t.y_m);
                            let r = c.center_floor.x.hypot(c.center_floor.y);
                            log += &format!(
                                "  FILL {} {:.2} r {r:.2} n {} J {:.2} at {:.4} {:.4}\n",
                                if d < 0.25 { "robot" } else { "other" },
                                f,
                                c.points,
                                c.cost,
                                c.center_floor.x,
                                c.center_floor.y
                            );
                        }
                    }
                }
            })
            .expect("the scenario runs");
            let m = &run.metrics;
            if env::<bool>("HEADING").unwrap_or(false) {
                log += &heading_errors(&run, *sensor, &traj.name, seed);
            }
            if config.tracker.shape == startrack::ShapeKnowledge::Learn {
                log += &learnt_figures(&run, &scenario, &config, &robot, *sensor, &traj.name, seed);
            }
            if env::<bool>("NEES").unwrap_or(false) {
                log += &nees_breakdown(&run, *sensor, &traj.name, seed);
            }
            let tally = Tally {
                detected: m.detected_visible_frames.unwrap_or(0),
                visible: m.visible_frames,
                false_detections: m.false_detections.unwrap_or(0),
                frames: m.frames,
                squared_error_m2: m.position_rmse_m.unwrap_or(f64::NAN).powi(2)
                    * m.track_frames as f64,
                track_frames: m.track_frames,
                causes,
                bands: band_counts,
                shares: share_counts,
            };
            let line = format!(
                "{log}{sensor} {:8} seed {seed:2} frames {:3} det-rate {:5.1}% ({}/{}) false {:3} rmse {:.4} bias r {:+.4} ±{:.4} t {:+.4} ±{:.4} heading {:.3} ({}) iou {:.3} nees {:.2} shape {:.4} track {} plane d {:.3} tilt {:.2}° from the initial guess",
                traj.name,
                m.frames,
                100.0 * m.detection_rate.unwrap_or(0.0),
                m.detected_visible_frames.unwrap_or(0),
                m.visible_frames,
                m.false_detections.unwrap_or(0),
                m.position_rmse_m.unwrap_or(f64::NAN),
                m.radial_bias_m.unwrap_or(f64::NAN),
                m.radial_std_m.unwrap_or(f64::NAN),
                m.tangential_bias_m.unwrap_or(f64::NAN),
                m.tangential_std_m.unwrap_or(f64::NAN),
                m.heading_rmse_rad.unwrap_or(f64::NAN),
                m.heading_frames,
                m.mean_iou.unwrap_or(f64::NAN),
                m.mean_nees.unwrap_or(f64::NAN),
                m.radial_rmse_m.unwrap_or(f64::NAN),
                m.track_frames,
                run.ground_plane.map_or(f64::NAN, |p| p[3]),
                run.ground_plane.map_or(f64::NAN, |p| {
                    let q = config.ground.initial_plane;
                    let dot = p[0] * q[0] + p[1] * q[1] + p[2] * q[2];
                    let norm = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
                    (dot / norm).clamp(-1.0, 1.0).acos().to_degrees()
                }),
            );
            (line, tally)
        })
        .collect();
    for (l, _) in &results {
        println!("{l}");
    }
    if seeds.len() > 1 {
        println!("aggregate over seeds {seeds:?}:");
        for sensor in &sensors {
            for traj in &trajs {
                let mut sum = Tally::default();
                for ((s, t, _), (_, tally)) in runs.iter().zip(&results) {
                    if s == sensor && t.name == traj.name {
                        sum.add(tally);
                    }
                }
                println!(
                    "{sensor} {:8} det-rate {:5.1}% ({}/{}) false {:3} ({:.2} % of {} frames) rmse {:.4}",
                    traj.name,
                    100.0 * sum.detected as f64 / sum.visible.max(1) as f64,
                    sum.detected,
                    sum.visible,
                    sum.false_detections,
                    100.0 * sum.false_detections as f64 / sum.frames.max(1) as f64,
                    sum.frames,
                    (sum.squared_error_m2 / sum.track_frames.max(1) as f64).sqrt(),
                );
                if verbose {
                    println!("  missed frames by cause: {:?}", sum.causes);
                }
                if bands {
                    println!("{}", band_line(*sensor, &traj.name, &sum));
                }
                if hidden {
                    println!("{}", share_line(*sensor, &traj.name, &sum));
                }
            }
        }
    }
}

/// Counts of one run, summed over seeds for the aggregate.
#[derive(Debug, Default, Clone)]
struct Tally {
    /// Missed frames by cause (`VERBOSE`: [`missed_frame`]).
    causes: std::collections::BTreeMap<&'static str, usize>,
    detected: usize,
    visible: usize,
    false_detections: usize,
    frames: usize,
    /// RMSE² × tracked frames, so that the aggregate RMSE weighs every tracked frame alike.
    squared_error_m2: f64,
    track_frames: usize,
    /// Per range band ([`band_of`]): [visible frames, detected frames].
    bands: [[usize; 2]; BANDS],
    /// Per quarter of the robot's share in view (`HIDDEN`): [visible frames, detected frames].
    shares: [[usize; 2]; SHARES],
}

impl Tally {
    fn add(&mut self, o: &Tally) {
        self.detected += o.detected;
        self.visible += o.visible;
        self.false_detections += o.false_detections;
        self.frames += o.frames;
        self.squared_error_m2 += o.squared_error_m2;
        self.track_frames += o.track_frames;
        for (cause, n) in &o.causes {
            *self.causes.entry(cause).or_insert(0) += n;
        }
        for (b, o) in self.bands.iter_mut().zip(&o.bands) {
            b[0] += o[0];
            b[1] += o[1];
        }
        for (b, o) in self.shares.iter_mut().zip(&o.shares) {
            b[0] += o[0];
            b[1] += o[1];
        }
    }
}

/// The learnt shape after the trajectory's last turn (`SHAPE=learn`): IoU beside the prior-circle
/// baseline, the radial RMSE over the body angles seen and not seen.
fn learnt_figures(
    run: &startrack::experiment::SimulatedRun,
    scenario: &Scenario,
    config: &Config,
    robot: &RobotModel,
    sensor: Sensor,
    traj: &str,
    seed: u64,
) -> String {
    let Some(from_s) = scenario.trajectory.turn_end_s() else {
        return String::new();
    };
    let model = startrack::internals::track::Model::new(&config.tracker, robot)
        .expect("a valid tracker configuration");
    let prior = model.prior_shape().mean_radius(model.gp().len());
    let truth_robot = scenario
        .robot
        .built(scenario.seed)
        .expect("the scenario's robot");
    let m = startrack::eval::learnt_shape(
        &run.truth,
        &run.tracks,
        &truth_robot,
        prior,
        from_s,
        &startrack::eval::EvalOptions::default(),
    );
    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
    format!(
        "{sensor} {traj:8} seed {seed:2} LEARNT after {from_s:.2} s: frames {} iou {} baseline {} seen rmse {} ({:.0} % of the body angles) unseen rmse {} unseen − prior {}\n",
        m.frames,
        f(m.mean_iou),
        f(m.baseline_iou),
        f(m.seen_rmse_m),
        100.0 * m.seen_fraction,
        f(m.unseen_rmse_m),
        f(m.unseen_from_prior_m),
    )
}

/// NEES split along and across the sensor ray (each 1-D, consistent ≈ 1), by track status, with
/// the filter's σ beside the error's RMS on each axis, and the frames of the first 2 s of each run
/// of track frames apart (`NEES=true`).
fn nees_breakdown(
    run: &startrack::experiment::SimulatedRun,
    sensor: Sensor,
    traj: &str,
    seed: u64,
) -> String {
    use std::collections::HashMap;
    let truth: HashMap<usize, &TruthRow> = run.truth.iter().map(|t| (t.frame, t)).collect();
    // [status tracking settled, tracking first 2 s, coasting] × (n, Σ e_r²/P_rr, Σ e_t²/P_tt,
    // Σ P_rr, Σ P_tt, Σ e_r², Σ e_t², Σ nees)
    let mut acc = [[0.0f64; 8]; 3];
    let mut start: Option<f64> = None;
    for r in &run.tracks {
        if !r.status.has_track() {
            start = None;
            continue;
        }
        let s0 = *start.get_or_insert(r.stamp_s);
        let (Some(t), Some(x), Some(y), Some(pxx), Some(pxy), Some(pyy)) = (
            truth.get(&r.frame),
            r.x_m,
            r.y_m,
            r.pxx_m2,
            r.pxy_m2,
            r.pyy_m2,
        ) else {
            continue;
        };
        let range = t.x_m.hypot(t.y_m);
        let u = [t.x_m / range, t.y_m / range];
        let e = [x - t.x_m, y - t.y_m];
        let er = e[0] * u[0] + e[1] * u[1];
        let et = e[1] * u[0] - e[0] * u[1];
        let prr = u[0] * u[0] * pxx + 2.0 * u[0] * u[1] * pxy + u[1] * u[1] * pyy;
        let ptt = u[1] * u[1] * pxx - 2.0 * u[0] * u[1] * pxy + u[0] * u[0] * pyy;
        let nees = startrack::eval::position_nees(e, pxx, pxy, pyy).unwrap_or(f64::NAN);
        let k = match (r.status.name(), r.stamp_s - s0 >= 2.0) {
            ("tracking", true) => 0,
            ("tracking", false) => 1,
            _ => 2,
        };
        for (i, v) in [
            1.0,
            er * er / prr,
            et * et / ptt,
            prr,
            ptt,
            er * er,
            et * et,
            nees,
        ]
        .into_iter()
        .enumerate()
        {
            acc[k][i] += v;
        }
    }
    let mut out = format!("{sensor} {traj:8} seed {seed:2} NEES");
    for (name, a) in ["settled", "first2s", "coast"].iter().zip(acc) {
        let n = a[0].max(1.0);
        out += &format!(
            " | {name} n {:3} nees {:.2} r {:.2} t {:.2} σr {:.2}/{:.2} σt {:.2}/{:.2} mm",
            a[0],
            a[7] / n,
            a[1] / n,
            a[2] / n,
            1e3 * (a[3] / n).sqrt(),
            1e3 * (a[5] / n).sqrt(),
            1e3 * (a[4] / n).sqrt(),
            1e3 * (a[6] / n).sqrt(),
        );
    }
    out + "\n"
}

/// The frames whose heading error exceeds 0.5 rad, with the true and estimated velocity
/// (`HEADING=true`).
fn heading_errors(
    run: &startrack::experiment::SimulatedRun,
    sensor: Sensor,
    traj: &str,
    seed: u64,
) -> String {
    use std::collections::HashMap;
    let truth: HashMap<usize, &TruthRow> = run.truth.iter().map(|t| (t.frame, t)).collect();
    let mut out = String::new();
    for r in &run.tracks {
        let (Some(t), Some(h), Some(vx), Some(vy)) =
            (truth.get(&r.frame), r.heading_rad, r.vx_mps, r.vy_mps)
        else {
            continue;
        };
        let e = {
            let d = h - t.heading_rad;
            d.sin().atan2(d.cos())
        };
        if e.abs() > 0.5 && vx.hypot(vy) >= 0.05 {
            out += &format!(
                "  {sensor} {traj} seed {seed} f{} {} heading err {e:+.2} truth v ({:+.2},{:+.2}) hd {:+.2} est v ({vx:+.2},{vy:+.2}) hd {h:+.2}\n",
                r.frame,
                r.status.name(),
                t.vx_mps,
                t.vy_mps,
                t.heading_rad
            );
        }
    }
    out
}

/// `0-9` (inclusive) or `0,3,5`.
fn parse_seeds(s: &str) -> Vec<u64> {
    match s.split_once('-') {
        Some((a, b)) => {
            let (a, b): (u64, u64) = (
                a.trim().parse().expect("SEEDS: a-b"),
                b.trim().parse().expect("SEEDS: a-b"),
            );
            (a..=b).collect()
        }
        None => s
            .split(',')
            .map(|v| v.trim().parse().expect("SEEDS: a list of integers"))
            .collect(),
    }
}

/// For a frame whose robot (≥ 50 visible points) was not found within 0.25 m: a line with the
/// chosen cluster, the candidates near the truth and the others offered to the tracker (cost ≤
/// `max_cost`), and the miss's cause (the categories of docs/simulator.md, "Where the bank stands"):
/// another candidate reported; the robot's candidate (within 0.25 m, J ≤ `max_cost`) offered beside
/// others, or alone, and not reported; a candidate within 0.25 m above γ3; one 0.25–0.4 m off; none.
fn missed_frame(
    out: &FrameOutput,
    t: &TruthRow,
    sensor: Sensor,
    trajectory: &str,
    max_cost: f64,
) -> Option<(String, &'static str)> {
    let dist = |c: &Candidate| (c.center_floor.x - t.x_m).hypot(c.center_floor.y - t.y_m);
    let found = out.robot_candidate();
    if t.visible_points < 50 || found.is_some_and(|x| dist(x) < 0.25) {
        return None;
    }
    let candidates = &out.detection.candidates;
    let near_ok = candidates
        .iter()
        .any(|c| dist(c) < 0.25 && c.cost <= max_cost);
    let others = candidates
        .iter()
        .any(|c| dist(c) >= 0.4 && c.may_be_robot(max_cost));
    let cause = if found.is_some() {
        "another candidate reported"
    } else if near_ok && others {
        "offered beside a rival, not reported"
    } else if near_ok {
        "offered alone, not reported"
    } else if candidates.iter().any(|c| dist(c) < 0.25) {
        "near, above the cost bar"
    } else if candidates.iter().any(|c| dist(c) < 0.4) {
        "0.25-0.4 m off"
    } else {
        "no candidate near"
    };
    let describe = |c: &Candidate| {
        format!(
            "[{} pts {:.2}x{:.2}x{:.2} J {:.2} fill {} d {:.2} at ({:.2},{:.2},{:.2}){}{}]",
            c.points,
            c.obb.edges_m[0],
            c.obb.edges_m[1],
            c.obb.edges_m[2],
            c.cost,
            c.fill.map_or("-".into(), |f| format!("{f:.2}")),
            dist(c),
            c.center_floor.x,
            c.center_floor.y,
            c.center_floor.z,
            if c.cut { " CUT" } else { "" },
            if c.part { " part" } else { "" }
        )
    };
    let near: Vec<String> = out
        .detection
        .candidates
        .iter()
        .filter(|c| dist(c) < 0.4)
        .map(describe)
        .collect();
    let offered: Vec<String> = out
        .detection
        .candidates
        .iter()
        .filter(|c| dist(c) >= 0.4 && c.may_be_robot(max_cost))
        .map(describe)
        .collect();
    let line = format!(
        "  {sensor} {trajectory} f{} truth ({:.2},{:.2}) visible {} chosen {:?} near {:?} also offered {:?} cause {cause}\n",
        t.frame,
        t.x_m,
        t.y_m,
        t.visible_points,
        found.map(describe),
        near,
        offered
    );
    Some((line, cause))
}

/// Range bands of the detection table: 0.5 m wide from 1 m to 5 m.
const BANDS: usize = 8;

/// The band of the robot's horizontal range from the sensor's foot (the floor frame's origin).
fn band_of(t: &TruthRow) -> Option<usize> {
    let b = ((t.x_m.hypot(t.y_m) - 1.0) / 0.5).floor();
    (b >= 0.0 && b < BANDS as f64).then_some(b as usize)
}

/// One line of the band table: detection rate (detected/visible) per band, `-` without frames.
fn band_line(sensor: Sensor, traj: &str, sum: &Tally) -> String {
    let mut line = format!("BANDS {sensor} {traj}");
    for (b, [visible, detected]) in sum.bands.iter().enumerate() {
        let lo = 1.0 + 0.5 * b as f64;
        let rate = rate_cell(*visible, *detected);
        line += &format!(" | {lo:.1}-{:.1} m {rate}", lo + 0.5);
    }
    line
}

/// A table cell: the detection rate with its counts, `-` without frames.
fn rate_cell(visible: usize, detected: usize) -> String {
    if visible == 0 {
        "-".to_string()
    } else {
        format!(
            "{:.1} % ({detected}/{visible})",
            100.0 * detected as f64 / visible as f64
        )
    }
}

/// Bands of the robot's share in view (`HIDDEN`): quarters from 0 to 100 %.
const SHARES: usize = 4;

/// One line of the share table (`HIDDEN`): detection rate (detected/visible) per quarter of the
/// robot's share in view, `-` without frames.
fn share_line(sensor: Sensor, traj: &str, sum: &Tally) -> String {
    let mut line = format!("HIDDEN {sensor} {traj} robot in view");
    for (b, [visible, detected]) in sum.shares.iter().enumerate() {
        let lo = 100 * b / SHARES;
        let rate = rate_cell(*visible, *detected);
        line += &format!(" | {lo}-{} % {rate}", lo + 100 / SHARES);
    }
    line
}

/// `TRAJ=far`: in the demo scene, a straight path 0.2 m right of the world x axis (clear of the
/// table and the chair), from x = 5.3 m back to 1.1 m, heading away from nothing: the robot comes
/// towards the sensors at 0.3 m/s (14 s), its range sweeping 5.3 → 1.1 m.
fn far_path() -> Trajectory {
    Trajectory {
        name: "far".into(),
        speed_mps: 0.3,
        start_m: [5.3, -0.2],
        heading_deg: 180.0,
        segments: vec![startrack::sim::Segment::Straight { length_m: 4.2 }],
    }
}

/// `STAGES`: a detector-only pass over the scenario; for each frame whose robot shows ≥ 50 points
/// and gives no candidate within 0.4 m of its centre, the robot's point count after each stage.
fn stage_traces(
    scenario: &Scenario,
    config: &Config,
    sensor: Sensor,
    traj: &str,
    seed: u64,
) -> String {
    let simulator = startrack::sim::Simulator::new(scenario).expect("the scenario runs");
    let mut detector: Option<startrack::Detector> = None;
    let mut out = String::new();
    for i in 0..simulator.frame_count() {
        let (frame, rows) = simulator.frame_all(i);
        let detector = match &mut detector {
            Some(d) => d,
            None => detector
                .insert(startrack::Detector::new(config, &frame.cloud).expect("a ground plane")),
        };
        let (found, t) = detector.detect_traced(&frame.cloud, 1);
        let truth = &rows[0];
        let near = found
            .candidates
            .iter()
            .any(|c| (c.center_floor.x - truth.x_m).hypot(c.center_floor.y - truth.y_m) < 0.4);
        if truth.visible_points < 50 || near {
            continue;
        }
        let clusters: Vec<String> = t
            .clusters
            .iter()
            .take(4)
            .map(|(n, mine, l1)| format!("{mine}/{n} pts l1 {l1:.2}"))
            .collect();
        out += &format!(
            "  STAGES {sensor} {traj} seed {seed} f{} range {:.2} robot points: input {} in area {} above ground {} below cap {} -> core {} border {} noise {}; clusters {:?}; in candidates {} (best {:?})\n",
            truth.frame,
            truth.x_m.hypot(truth.y_m),
            t.input,
            t.in_area,
            t.above_ground,
            t.clustered,
            t.core,
            t.border,
            t.noise,
            clusters,
            t.in_candidates,
            t.best_candidate,
        );
    }
    out
}
