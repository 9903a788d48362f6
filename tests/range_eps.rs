//! Clustering by range (`cluster.eps = "range"`) on the demo scene's far path: the robot drives
//! from 5.0 m to 3.5 m straight at the sensors, the operation area widened to 5.7 m ahead as a
//! user would. With the one eps of the presets the D435i's depth noise (σ_z 4–9 cm there) leaves
//! no core point on the robot; with eps by range the detector offers it. The figures over the whole far path
//! and the random rooms are in docs/presets.md, "Clustering by range".

use startrack::experiment::run_simulated;
use startrack::sim::{Scenario, Segment, Trajectory};
use startrack::{Config, EpsMode, RobotModel, Sensor};

/// Frames of the far path from 5.0 m to 3.5 m (seed 0) whose robot shows ≥ 50 points, and those
/// among them where the detector offers the robot: a candidate within 0.25 m of its centre with
/// J ≤ γ3 (the clustering's part; the tracker's start-up frames aside).
fn far_run(sensor: Sensor, eps: EpsMode) -> (usize, usize) {
    let trajectory = Trajectory {
        name: "far".into(),
        speed_mps: 0.3,
        start_m: [5.0, -0.2],
        heading_deg: 180.0,
        segments: vec![Segment::Straight { length_m: 1.5 }],
    };
    let mut scenario = Scenario::preset(sensor, trajectory);
    scenario.stereo.rate_hz = 5.0;
    let mut config = Config::preset(sensor);
    config.cluster.eps = eps;
    match sensor {
        Sensor::Cube1 => config.area.max_m[1] = 5.7,
        Sensor::D435i => config.area.max_m[2] = 5.7,
    }
    let (mut offered, mut visible) = (0, 0);
    let max_cost = config.target.max_cost;
    run_simulated(&scenario, &config, &RobotModel::turtlebot4(), |out, t| {
        if t.visible_points >= 50 {
            visible += 1;
            offered += usize::from(out.detection.candidates.iter().any(|c| {
                c.may_be_robot(max_cost)
                    && (c.center_floor.x - t.x_m).hypot(c.center_floor.y - t.y_m) <= 0.25
            }));
        }
    })
    .expect("the far path runs");
    (offered, visible)
}

#[test]
fn the_d435i_finds_the_robot_at_3_5_to_5_m_only_with_eps_by_range() {
    let (fixed, visible) = far_run(Sensor::D435i, EpsMode::Fixed);
    let (by_range, visible_too) = far_run(Sensor::D435i, EpsMode::Range);
    assert_eq!(visible, visible_too);
    assert!(visible >= 20, "{visible}");
    assert!(
        by_range as f64 >= 0.9 * visible as f64 && fixed as f64 <= 0.2 * visible as f64,
        "fixed {fixed}, by range {by_range} of {visible}"
    );
}

#[test]
fn the_cube_keeps_the_robot_at_3_5_to_5_m_with_eps_by_range() {
    let (by_range, visible) = far_run(Sensor::Cube1, EpsMode::Range);
    assert!(visible >= 15, "{visible}");
    assert!(
        by_range as f64 >= 0.9 * visible as f64,
        "{by_range} of {visible}"
    );
}
