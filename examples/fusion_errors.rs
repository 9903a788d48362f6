//! Diagnoses the demo's fused track (docs/fusion.md, "What the demo measures"): simulates the Cube 1
//! and the D435i on one trajectory as the demo does (the presets, the robot as built), keeps each
//! sensor's contours, and prints
//! - per sensor, the contour points' radial residual against the robot as built (the innovation the
//!   measurement model sees, without the GP's R_f) beside the std their R states, split into the
//!   per-frame mean and the scatter within a frame;
//! - the fused track's error (known extrinsics) along and across each sensor's ray, after each
//!   sensor's updates, and the same tracker fed one sensor alone.
//!
//! Env: SEEDS (`0-4` or `0,3`), TRAJ (straight|turn, default both). Diagnostics, not settings:
//! EXTR=true places each sensor's fitted floor frame where the true floor frame is (as a single
//! run is scored); CUBE_SIGMA_M, CAM_SIGMA_M override a sensor's σ_m in the fused tracker;
//! CUBE_SHIFT_MM moves the Cube's contour points along their rays, away from the sensor;
//! CUBE_FRONT=s keeps the Cube's points whose outline normal (against the truth) is within asin(s)
//! of the direction to the sensor; CUBE_SMEAR_S=T adds (T²/12) v vᵀ (v the fused track's velocity)
//! to the Cube's point covariances; SPEED, DURATION override the trajectory's speed and the run's
//! length. `cargo run --release --example fusion_errors` (seed 0: about 25 s).
use nalgebra::{Matrix2, Vector2};
use rayon::prelude::*;
use startrack::eval::align::Se2;
use startrack::fusion::simulated::{true_world_from_floor, truth_to_world};
use startrack::fusion::{self, Extrinsics, FusedStep, FusedTracker, FusionSensor};
use startrack::runfiles::TruthRow;
use startrack::sim::{Scenario, Simulator, Trajectory};
use startrack::{Config, Contour, Pipeline, RobotModel, Sensor};

struct Frame1 {
    stamp_s: f64,
    contour: Contour,
    truth: TruthRow,
    /// The sensor's own track's position error (world frame), if it had a track.
    single_err: Option<Vector2<f64>>,
}

struct Run1 {
    sensor: Sensor,
    frames: Vec<Frame1>,
    known: Se2,
    truth_frame: Se2,
    built: RobotModel,
}

fn seeds() -> Vec<u64> {
    let s = std::env::var("SEEDS").unwrap_or_else(|_| "0".into());
    if let Some((a, b)) = s.split_once('-') {
        (a.parse().unwrap()..=b.parse().unwrap()).collect()
    } else {
        s.split(',').map(|v| v.parse().unwrap()).collect()
    }
}

fn simulate(sensor: Sensor, trajectory: Trajectory, seed: u64) -> Run1 {
    let mut scenario = Scenario {
        seed,
        ..Scenario::preset(sensor, trajectory)
    };
    // Diagnostic: SPEED (m/s) and DURATION (s) override the trajectory's.
    if let Some(v) = std::env::var("SPEED").ok().and_then(|v| v.parse().ok()) {
        scenario.trajectory.speed_mps = v;
        scenario.duration_s = scenario.trajectory.duration_s();
    }
    if let Some(v) = std::env::var("DURATION").ok().and_then(|v| v.parse().ok()) {
        scenario.duration_s = v;
    }
    let sim = Simulator::new(&scenario).unwrap();
    let built = scenario.robot.built(seed).unwrap();
    let truth_frame = true_world_from_floor(&sim);
    let config = Config::preset(sensor);
    let mut pipeline = Pipeline::new(&config, &RobotModel::turtlebot4()).unwrap();
    let mut frames = Vec::new();
    let mut floor = None;
    for i in 0..sim.frame_count() {
        let (frame, row) = sim.frame(i);
        let out = pipeline.step(&frame, &mut ()).unwrap();
        floor.get_or_insert(out.floor);
        let truth = truth_to_world(&row, &truth_frame);
        let single_err = out
            .track
            .as_ref()
            .filter(|t| t.status.has_track())
            .and_then(|t| t.estimate.as_ref())
            .map(|e| {
                let p = truth_frame.apply([e.position().x, e.position().y]);
                Vector2::new(p[0] - truth.x_m, p[1] - truth.y_m)
            });
        frames.push(Frame1 {
            stamp_s: out.stamp_s,
            contour: out.contour,
            truth,
            single_err,
        });
    }
    let s = sim.scenario();
    let known = Extrinsics::WorldFromSensor(s.sensor.pose.world_from_sensor(s.sensor.kind))
        .world_from_floor(&floor.unwrap())
        .0;
    Run1 {
        sensor,
        frames,
        known,
        truth_frame,
        built,
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn std(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

/// The robot's true radius at body angle θ (the bumper as built).
fn true_radius(built: &RobotModel, r0: f64, theta: f64) -> f64 {
    r0 + built.outline_deviation.map_or(0.0, |d| d.at(theta))
}

fn residuals(run: &Run1, sigma_m: f64, r0: f64) {
    let c = fusion::rotation(&run.known);
    let t = Vector2::new(run.known.t_m[0], run.known.t_m[1]);
    let (mut all_e, mut all_var, mut frame_means, mut frame_mean_var, mut within) =
        (vec![], vec![], vec![], vec![], vec![]);
    let (mut sensor_var, mut along_var, mut across_var) = (vec![], vec![], vec![]);
    // Residuals by where on the arc: |sin| of the angle between the outline's normal and the
    // direction to the sensor (0: facing it, 1: the silhouette), leading or trailing side.
    let mut by_arc: Vec<Vec<f64>> = vec![vec![]; 8];
    for f in &run.frames {
        if f.contour.points.len() < 3 {
            continue;
        }
        let centre = Vector2::new(f.truth.x_m, f.truth.y_m);
        let mut es = vec![];
        let mut vs = vec![];
        for (j, p) in f.contour.points.iter().enumerate() {
            let z = c * p + t;
            let w = z - centre;
            let rho = w.norm();
            let u = w / rho;
            let theta = w.y.atan2(w.x) - f.truth.heading_rad;
            let e = rho - true_radius(&run.built, r0, theta);
            let n = f
                .contour
                .noise
                .get(j)
                .map_or(Matrix2::zeros(), |n| c * n * c.transpose());
            let var = (u.transpose() * n * u)[0] + sigma_m * sigma_m;
            sensor_var.push((u.transpose() * n * u)[0]);
            // Along the sensor's ray and across it.
            let ray = (z - t).normalize();
            along_var.push((ray.transpose() * n * ray)[0]);
            let perp = Vector2::new(-ray.y, ray.x);
            across_var.push((perp.transpose() * n * perp)[0]);
            let to_sensor = -ray;
            let sin_inc = to_sensor.x * u.y - to_sensor.y * u.x;
            let v = Vector2::new(f.truth.vx_mps, f.truth.vy_mps);
            let v_tan = to_sensor.x * v.y - to_sensor.y * v.x;
            let leading = sin_inc * v_tan > 0.0;
            let b = ((sin_inc.abs() * 4.0).floor() as usize).min(3) + if leading { 4 } else { 0 };
            if v.norm() > 0.01 {
                by_arc[b].push(e);
            }
            es.push(e);
            vs.push(var);
        }
        let m = mean(&es);
        frame_means.push(m);
        frame_mean_var.push(mean(&vs) / es.len() as f64);
        within.extend(es.iter().map(|e| e - m));
        all_e.extend(es);
        all_var.extend(vs);
    }
    println!(
        "  {:>6}: {} points in {} frames; residual mean {:+.2} mm, RMS {:.2} mm, std {:.2} mm; R states {:.2} mm \
         (sensor part {:.2} mm: along ray {:.2}, across {:.2}; σ_m {:.1} mm)",
        run.sensor.to_string(),
        all_e.len(),
        frame_means.len(),
        1e3 * mean(&all_e),
        1e3 * rms(&all_e),
        1e3 * std(&all_e),
        1e3 * mean(&all_var).sqrt(),
        1e3 * mean(&sensor_var).sqrt(),
        1e3 * mean(&along_var).sqrt(),
        1e3 * mean(&across_var).sqrt(),
        1e3 * sigma_m,
    );
    println!(
        "          per-frame mean: RMS {:.2} mm, std over frames {:.2} mm, R says {:.2} mm; scatter within a frame RMS {:.2} mm",
        1e3 * rms(&frame_means),
        1e3 * std(&frame_means),
        1e3 * mean(&frame_mean_var).sqrt(),
        1e3 * rms(&within),
    );
    let cell = |v: &Vec<f64>| format!("{:+.1}±{:.1} ({})", 1e3 * mean(v), 1e3 * std(v), v.len());
    println!(
        "          by |sin incidence| 0-.25/.25-.5/.5-.75/.75-1, trailing: {} {} {} {}; leading: {} {} {} {}",
        cell(&by_arc[0]),
        cell(&by_arc[1]),
        cell(&by_arc[2]),
        cell(&by_arc[3]),
        cell(&by_arc[4]),
        cell(&by_arc[5]),
        cell(&by_arc[6]),
        cell(&by_arc[7]),
    );
}

/// One fused (or single) pass: per taken frame, its sensor and the position error (world frame).
fn fuse(
    runs: &[&Run1],
    use_sensor: &[bool],
    extrinsics: &[Se2],
) -> Vec<(usize, Vector2<f64>, f64)> {
    let configs: Vec<Config> = runs.iter().map(|r| Config::preset(r.sensor)).collect();
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<f64>().ok());
    let specs: Vec<FusionSensor> = configs
        .iter()
        .enumerate()
        .map(|(k, c)| FusionSensor {
            sigma_m_m: env(["CUBE_SIGMA_M", "CAM_SIGMA_M"][k]).unwrap_or(c.tracker.sigma_m_m),
        })
        .collect();
    let shift = [env("CUBE_SHIFT_MM").unwrap_or(0.0) * 1e-3, 0.0];
    let mut tracker =
        FusedTracker::new(&configs[0].tracker, &RobotModel::turtlebot4(), &specs).unwrap();
    let mut next = vec![0usize; runs.len()];
    let mut out = Vec::new();
    while let Some(k) = (0..runs.len())
        .filter(|&k| use_sensor[k] && next[k] < runs[k].frames.len())
        .min_by(|&a, &b| {
            runs[a].frames[next[a]]
                .stamp_s
                .total_cmp(&runs[b].frames[next[b]].stamp_s)
        })
    {
        let f = &runs[k].frames[next[k]];
        next[k] += 1;
        // Diagnostic: each point moved along its ray, away from the sensor (floor frame).
        // Diagnostic: CUBE_FRONT=s keeps the Cube's points whose outline normal (against the truth)
        // is within asin(s) of the direction to the sensor.
        let front = env("CUBE_FRONT").filter(|_| k == 0);
        let (mut points, mut noise) = (Vec::new(), Vec::new());
        let c = fusion::rotation(&extrinsics[k]);
        let t = Vector2::new(extrinsics[k].t_m[0], extrinsics[k].t_m[1]);
        let centre = Vector2::new(f.truth.x_m, f.truth.y_m);
        for (j, p) in f.contour.points.iter().enumerate() {
            let z = c * p + t;
            let u = (z - centre).normalize();
            let to_sensor = (t - z).normalize();
            let sin_inc = (to_sensor.x * u.y - to_sensor.y * u.x).abs();
            if front.is_some_and(|s| sin_inc > s) {
                continue;
            }
            points.push(p + p.normalize() * shift[k]);
            // Diagnostic: CUBE_SMEAR_S=T adds the scan's smear along the track's velocity,
            // (T²/12) v vᵀ, to the Cube's points.
            let smear = match (
                env("CUBE_SMEAR_S").filter(|_| k == 0),
                tracker.tracker().estimate(),
            ) {
                (Some(scan), Some(e)) => {
                    let v = c.transpose() * e.velocity();
                    v * v.transpose() * (scan * scan / 12.0)
                }
                _ => Matrix2::zeros(),
            };
            if let Some(n) = f.contour.noise.get(j) {
                noise.push(*n + smear);
            }
        }
        let step = tracker
            .step(k, f.stamp_s, &extrinsics[k], &points, &noise)
            .unwrap();
        if let FusedStep::Taken { output, .. } = step
            && output.status.has_track()
            && let Some(e) = output.estimate
        {
            let err = e.position() - Vector2::new(f.truth.x_m, f.truth.y_m);
            out.push((k, err, f.stamp_s));
        }
    }
    out
}

/// The error's mean and std along and across `ray_of(frame)`.
fn split(
    errors: &[(usize, Vector2<f64>, f64)],
    origin: Vector2<f64>,
    truth: &dyn Fn(f64) -> Vector2<f64>,
) -> String {
    let (mut a, mut c) = (vec![], vec![]);
    for (_, e, t) in errors {
        let u = (truth(*t) - origin).normalize();
        a.push(e.dot(&u));
        c.push(u.x * e.y - u.y * e.x);
    }
    format!(
        "along {:+.2} ± {:.2}, across {:+.2} ± {:.2} mm",
        1e3 * mean(&a),
        1e3 * std(&a),
        1e3 * mean(&c),
        1e3 * std(&c)
    )
}

fn report(name: &str, errors: &[(usize, Vector2<f64>, f64)], runs: &[&Run1]) {
    if let Ok(dir) = std::env::var("DUMP") {
        let mut text = String::from("sensor,t,ex,ey\n");
        for (k, e, t) in errors {
            text += &format!("{k},{t},{},{}\n", e.x, e.y);
        }
        let file = format!("{dir}/{}.csv", name.replace([' ', ','], "_"));
        std::fs::write(file, text).unwrap();
    }
    let norm: Vec<f64> = errors.iter().map(|e| e.1.norm()).collect();
    let by = |k: usize| -> Vec<f64> {
        errors
            .iter()
            .filter(|e| e.0 == k)
            .map(|e| e.1.norm())
            .collect()
    };
    let truth = |t: f64| -> Vector2<f64> {
        // The truth at the nearest frame of either run.
        let mut best = (f64::INFINITY, Vector2::zeros());
        for r in runs {
            for f in &r.frames {
                let d = (f.stamp_s - t).abs();
                if d < best.0 {
                    best = (d, Vector2::new(f.truth.x_m, f.truth.y_m));
                }
            }
        }
        best.1
    };
    // The error about the bumper's own centre: the as-built outline's first harmonic (a₁, b₁) is
    // a shift of the bumper against the body centre, rotated by the heading into the world.
    let heading = |t: f64| -> f64 {
        let mut best = (f64::INFINITY, 0.0);
        for r in runs {
            for f in &r.frames {
                let d = (f.stamp_s - t).abs();
                if d < best.0 {
                    best = (d, f.truth.heading_rad);
                }
            }
        }
        best.1
    };
    let shift = runs[0]
        .built
        .outline_deviation
        .map_or(Vector2::zeros(), |d| Vector2::new(d.cos_m[0], d.sin_m[0]));
    let about_bumper: Vec<f64> = errors
        .iter()
        .map(|(_, e, t)| {
            let (s, c) = heading(*t).sin_cos();
            (e - nalgebra::Matrix2::new(c, -s, s, c) * shift).norm()
        })
        .collect();
    println!(
        "  {name:<28} RMSE about the bumper's centre {:.2} mm",
        1e3 * rms(&about_bumper)
    );
    let mean_e = errors.iter().map(|e| e.1).sum::<Vector2<f64>>() / errors.len().max(1) as f64;
    let scatter: Vec<f64> = errors.iter().map(|e| (e.1 - mean_e).norm()).collect();
    println!(
        "  {name:<28} RMSE {:.2} mm over {} rows (after cube1 {:.2} mm / {}, after d435i {:.2} mm / {}); mean error ({:+.2}, {:+.2}) mm, scatter RMS {:.2} mm",
        1e3 * rms(&norm),
        norm.len(),
        1e3 * rms(&by(0)),
        by(0).len(),
        1e3 * rms(&by(1)),
        by(1).len(),
        1e3 * mean_e.x,
        1e3 * mean_e.y,
        1e3 * rms(&scatter),
    );
    for r in runs {
        let o = Vector2::new(r.known.t_m[0], r.known.t_m[1]);
        println!(
            "      about {}'s ray: {}",
            r.sensor,
            split(errors, o, &truth)
        );
    }
}

fn main() {
    let trajectories: Vec<Trajectory> = match std::env::var("TRAJ").ok().as_deref() {
        Some("straight") => vec![Trajectory::straight()],
        Some("turn") => vec![Trajectory::turn()],
        _ => vec![Trajectory::straight(), Trajectory::turn()],
    };
    let r0 = RobotModel::turtlebot4().footprint_radius_m();
    let jobs: Vec<(u64, Trajectory, Sensor)> = seeds()
        .into_iter()
        .flat_map(|s| {
            trajectories
                .iter()
                .flat_map(move |t| [Sensor::Cube1, Sensor::D435i].map(|k| (s, t.clone(), k)))
        })
        .collect();
    let runs: Vec<Run1> = jobs
        .par_iter()
        .map(|(s, t, k)| simulate(*k, t.clone(), *s))
        .collect();
    for (pair, job) in runs.chunks(2).zip(jobs.chunks(2)) {
        println!(
            "seed {} {}: (bumper r0 {:.4} m)",
            job[0].0, job[0].1.name, r0
        );
        let [cube, cam] = [&pair[0], &pair[1]];
        if let Some(d) = cube.built.outline_deviation {
            println!(
                "  as built: a0 {:+.2} mm, first harmonic (body x, y) ({:+.2}, {:+.2}) mm, second ({:+.2}, {:+.2}) mm",
                1e3 * d.constant_m,
                1e3 * d.cos_m[0],
                1e3 * d.sin_m[0],
                1e3 * d.cos_m[1],
                1e3 * d.sin_m[1]
            );
        }
        for r in [cube, cam] {
            residuals(r, Config::preset(r.sensor).tracker.sigma_m_m, r0);
            let single: Vec<(usize, Vector2<f64>, f64)> = r
                .frames
                .iter()
                .filter_map(|f| f.single_err.map(|e| (0, e, f.stamp_s)))
                .collect();
            report(&format!("{} own pipeline", r.sensor), &single, &[r]);
        }
        let both = [cube, cam];
        // EXTR=true: each sensor's fitted floor frame placed as the true floor frame (what the
        // single runs' scoring does).
        let known = if std::env::var("EXTR").is_ok_and(|v| v == "true") {
            [cube.truth_frame, cam.truth_frame]
        } else {
            [cube.known, cam.known]
        };
        report("fused", &fuse(&both, &[true, true], &known), &both);
        report(
            "one tracker, cube1 alone",
            &fuse(&both, &[true, false], &known),
            &both,
        );
        report(
            "one tracker, d435i alone",
            &fuse(&both, &[false, true], &known),
            &both,
        );
    }
}
