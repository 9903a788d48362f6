//! Prints the detector's view table (`src/detect/views.rs`): the box edges and the fill of the
//! cluster the detector would make of the robot at each range and heading. Env: URDF (default the shipped
//! TurtleBot 4), SENSOR (cube1|d435i, default d435i), HEIGHT (sensor height above the floor, m;
//! default 0.5), NEAR, FAR (m; default 0.5 and 3.0). Uses the sensor's preset for γ2, ε, min_points
//! and the limits. Run: `cargo run --release --example views`.

use startrack::internals::detect::Limits;
use startrack::internals::detect::views::{HEADINGS, RANGE_STEP_M, ViewSetup, ViewTable};
use startrack::{Config, RobotModel, Sensor};

fn env<T: std::str::FromStr>(k: &str) -> Option<T> {
    std::env::var(k).ok().and_then(|v| v.parse().ok())
}

fn main() {
    let sensor: Sensor = env("SENSOR").unwrap_or(Sensor::D435i);
    let mut config = Config::preset(sensor);
    let robot = match env::<String>("URDF") {
        Some(p) => {
            config.target.urdf = Some(p.clone().into());
            RobotModel::from_urdf_file(std::path::Path::new(&p)).expect("URDF")
        }
        None => RobotModel::turtlebot4(),
    };
    let limits = Limits::from_config(&config, &robot);
    let setup = ViewSetup {
        sensor,
        sensor_height_m: env("HEIGHT").unwrap_or(0.5),
        remove_m: config.ground.remove_m,
        max_height_m: limits.max_height_m.unwrap_or(f64::INFINITY),
        eps_m: config.cluster.eps_m,
        min_points: config.cluster.min_points,
        min_candidate_points: config.target.min_points,
        stack_span_m: limits.stack_span_m,
    };
    let (near, far) = (env("NEAR").unwrap_or(0.5), env("FAR").unwrap_or(3.0));
    let start = std::time::Instant::now();
    let table = ViewTable::new(&robot, &setup, near, far);
    eprintln!(
        "table built in {:.1} ms",
        start.elapsed().as_secs_f64() * 1e3
    );
    let (first, _) = table.range_span_m();
    for i in 0.. {
        let (Some(row), Some(fills)) = (table.at(i), table.fills_at(i)) else {
            break;
        };
        let r = first + i as f64 * RANGE_STEP_M;
        for (k, (v, fill)) in row.iter().zip(fills).enumerate() {
            let yaw = 180.0 * k as f64 / HEADINGS as f64;
            let fill = fill.map_or("-".into(), |f| format!("{f:.2}"));
            match v {
                Some(f) => println!(
                    "r {r:.2} yaw {yaw:5.1}  {:.3} x {:.3} x {:.3}  var {:.4}  fill {fill}",
                    f[0], f[1], f[2], f[3]
                ),
                None => println!("r {r:.2} yaw {yaw:5.1}  none"),
            }
        }
    }
}
