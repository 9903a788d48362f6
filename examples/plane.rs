use startrack::Sensor;
use startrack::config::Config;
use startrack::detect::ground::fit_ground_plane;
use startrack::sim::{self, Scenario, Trajectory};
fn main() {
    for sensor in Sensor::ALL {
        let config = Config::preset(sensor);
        let scen = Scenario::preset(sensor, Trajectory::turn());
        let (frame, truth) = sim::run(&scen).unwrap().next().unwrap();
        let pts = &frame.cloud.points;
        // floor points: true plane
        let floor = startrack::Plane::from_coefficients(if sensor == Sensor::D435i {
            [0.0, -1.0, 0.0, 0.5]
        } else {
            [
                0.0,
                -(20f64.to_radians().sin()),
                20f64.to_radians().cos(),
                1.0,
            ]
        })
        .unwrap();
        let mut h = [0usize; 8];
        for p in pts {
            let d = floor
                .signed_distance(&nalgebra::Vector3::new(
                    p[0] as f64,
                    p[1] as f64,
                    p[2] as f64,
                ))
                .abs();
            let b = ((d / 0.005) as usize).min(7);
            h[b] += 1;
        }
        println!(
            "{sensor}: {} pts, |dist to true floor| histogram (5 mm bins) {:?}",
            pts.len(),
            h
        );
        for seed in 0..5 {
            let mut g = config.ground.clone();
            g.seed = seed;
            g.sample_size = 3;
            let fit = fit_ground_plane(pts, &g).unwrap();
            println!("  seed {seed}: {:?}", fit.plane.coefficients());
        }
        let _ = truth;
    }
}
