//! Scratch: detection/tracking quality on the simulated runs. Env: SENSOR, EPS, MINPTS, N, VERBOSE.
use startrack::config::Config;
use startrack::detect::Detector;
use startrack::sim::{self, Scenario, Trajectory};
use startrack::track::Tracker;
use startrack::{RobotModel, Sensor};

fn env<T: std::str::FromStr>(k: &str) -> Option<T> { std::env::var(k).ok().and_then(|v| v.parse().ok()) }

fn main() {
    let robot = RobotModel::turtlebot4();
    let sensors: Vec<Sensor> = match std::env::var("SENSOR").ok() { Some(s) => vec![s.parse().unwrap()], None => Sensor::ALL.to_vec() };
    for sensor in sensors {
        for traj in [Trajectory::straight(), Trajectory::turn()] {
            let mut config = Config::preset(sensor);
            if let Some(e) = env("EPS") { config.cluster.eps_m = e; }
            if let Some(e) = env("MINPTS") { config.cluster.min_points = e; }
            if let Some(e) = env("N") { config.ground.sample_size = e; }
            if let Some(e) = env("SIGMA_M") { config.tracker.sigma_m_m = e; }
            let verbose: bool = env("VERBOSE").unwrap_or(false);
            let scen = Scenario::preset(sensor, traj.clone());
            let mut det: Option<Detector> = None;
            let mut tracker = Tracker::new(&config.tracker, &robot).unwrap();
            let (mut vis, mut found, mut frames, mut detected) = (0, 0, 0, 0);
            let (mut se, mut ntr, mut nees, mut t_det) = (0.0, 0, 0.0, 0.0);
            let mut after = 0usize;
            for (frame, truth) in sim::run(&scen).unwrap() {
                if det.is_none() { det = Some(Detector::new(&config, &frame.cloud).unwrap()); }
                let d = det.as_mut().unwrap();
                let t1 = std::time::Instant::now();
                let fd = d.detect(&frame.cloud);
                t_det += t1.elapsed().as_secs_f64();
                after += fd.stats.after_ground;
                frames += 1;
                let dist = |c: &startrack::detect::Candidate| ((c.center_floor.x - truth.x_m).powi(2) + (c.center_floor.y - truth.y_m).powi(2)).sqrt();
                let ok = fd.detection.as_ref().map(|x| dist(&x.robot) < 0.25).unwrap_or(false);
                if fd.detection.is_some() { detected += 1; }
                if truth.visible_points >= 50 { vis += 1; if ok { found += 1; } }
                if verbose && !ok {
                    let robot_c = fd.candidates.iter().filter(|c| dist(c) < 0.25).map(|c| (c.points, c.obb.edges_m.map(|e| (e * 1000.0).round() / 1000.0), (c.cost * 1000.0).round() / 1000.0)).collect::<Vec<_>>();
                    let chosen = fd.detection.as_ref().map(|x| (x.robot.center_floor.x, x.robot.center_floor.y, x.robot.obb.edges_m, x.robot.cost));
                    eprintln!("  f{} t=({:.2},{:.2}) vis {} chosen {:?} robot-cands {:?}", truth.frame, truth.x_m, truth.y_m, truth.visible_points, chosen, robot_c);
                }
                let floor = *d.floor();
                let contour = fd.detection.as_ref().map(|x| tracker.contour(x, &floor, frame.stamp_s));
                let out = tracker.step(truth.frame, frame.stamp_s, contour.as_ref().map(|c| c.points.as_slice())).unwrap();
                if let Some(e) = &out.estimate {
                    let p = e.position();
                    let (ex, ey) = (p.x - truth.x_m, p.y - truth.y_m);
                    se += ex * ex + ey * ey; ntr += 1;
                    let c = e.pos_cov(); let det2 = c[(0,0)]*c[(1,1)] - c[(0,1)]*c[(1,0)];
                    nees += (c[(1,1)]*ex*ex - 2.0*c[(0,1)]*ex*ey + c[(0,0)]*ey*ey) / det2;
                }
            }
            println!("{sensor} {}: frames {frames} detected {detected} visible {vis} found {found} ({:.1}%) rmse {:.3} nees {:.2} tracked {ntr} det {:.2} ms/frame after-ground {}",
                traj.name, 100.0 * found as f64 / vis.max(1) as f64, (se / ntr.max(1) as f64).sqrt(), nees / ntr.max(1) as f64, 1e3 * t_det / frames as f64, after / frames);
        }
    }
}
