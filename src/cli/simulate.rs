//! `startrack simulate`: one sensor watching the robot drive a trajectory, written as files.
//!
//! Takes the sensor preset, a trajectory (preset name or TOML file), an optional scene file, seed,
//! duration and resolution; writes `DIR/frames/NNNNNN.pcd` (binary, fields x y z label, label 1 =
//! robot, and for the Cube `time`, each pulse's seconds after the stamp), `DIR/timestamps.csv`, `DIR/truth.csv` (floor frame) and `DIR/scenario.toml`, which
//! `--scenario` reads back to rerun the same frames byte for byte. `--scene random --sensor S --seed N`
//! draws the whole scenario (room, clutter, mount, path) from the seed and also writes
//! `DIR/config.toml`, the configuration for that room and mount (`startrack track --config`).
//! `--robots N` (2 or 3) puts N robots on crossing paths (`sim::with_crossing_robots`), in the
//! preset's room or a random one; truth.csv then has one row per robot per frame (`robot_id`), and
//! `DIR/config.toml` is written with `target.max_robots = N` and the operation area and initial
//! ground plane for the paths and the mount (`sim::scene_config`). `--person` adds a person walking
//! past robot 0 (`sim::with_person`), whose floor-frame path goes to `DIR/person.csv`. With
//! `--format mcap`, `/truth` carries one Odometry per robot per frame (`child_frame_id` `robot`, or
//! `robot_<id>` with several).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::Context;
use rayon::prelude::*;
use startrack::Sensor;
use startrack::io::{McapRecorder, OdometryData, Recorder, StampRow, topics, write_timestamps};
use startrack::runfiles::{TruthRow, write_people, write_truth};
use startrack::sim::{Resolution, Scenario, Scene, Simulator, StereoModel, Trajectory};

use super::common::parse_sensor;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Sensor preset: `cube1` or `d435i`.
    #[arg(long, value_parser = parse_sensor, required_unless_present = "scenario")]
    pub sensor: Option<Sensor>,
    /// `straight`, `turn`, or a trajectory TOML file (segments or waypoints); not with
    /// `--scene random` or `--robots`, which draw their own paths.
    #[arg(long, required_unless_present_any = ["scenario", "scene", "robots"])]
    pub trajectory: Option<String>,
    /// 2 or 3 robots of the same model on straight paths that cross (at 45° or more, never nearer
    /// than 0.5 m centre to centre), drawn from `--seed` in the scene's room, inside the sensor's
    /// view and range (docs/simulator.md, "Several robots"); truth.csv then has a row per robot per
    /// frame, and config.toml the operation area around the paths and `target.max_robots`.
    #[arg(long, value_name = "N", conflicts_with_all = ["scenario", "trajectory"])]
    pub robots: Option<usize>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the noise stream, and with `--scene random` of the scene.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Simulated time span (default: the trajectory's duration).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Scene TOML (default: the built-in room), or `random`: a random room, clutter, mount and path
    /// drawn from `--seed` (docs/simulator.md, "Random scenes"), written with the `config.toml` for
    /// that room and mount.
    #[arg(long, value_name = "FILE|random")]
    pub scene: Option<PathBuf>,
    /// D435i depth resolution: 848x480 (default) or 640x480.
    #[arg(long)]
    pub resolution: Option<Resolution>,
    /// D435i: keep invalid pixels as NaN points (an organized width × height cloud).
    #[arg(long)]
    pub organized: bool,
    /// A person walks past robot 0 (legs, torso, head; drawn from the seed: docs/simulator.md, "A
    /// walking person"): clutter both sensors see, which the detector must not take for the robot.
    /// Saved in scenario.toml (`[[people]]`); where they walk, per frame in the floor frame, goes
    /// to DIR/person.csv; truth.csv stays the robots'.
    #[arg(long)]
    pub person: bool,
    /// Output format: `pcd` (DIR/frames/NNNNNN.pcd) or `mcap` (DIR/run.mcap, a rosbag2 MCAP with the
    /// points as sensor_msgs/msg/PointCloud2 on /points, in the sensor frame, and the truth as
    /// nav_msgs/msg/Odometry on /truth, in the floor frame: per frame one message per robot,
    /// child_frame_id `robot` for a single robot, `robot_<id>` with several).
    #[arg(long, value_enum, default_value_t = Format::Pcd)]
    pub format: Format,
    /// With `--format mcap` and the D435i: record the depth images instead of the points, as the
    /// camera's ROS driver publishes them: sensor_msgs/msg/Image (16UC1, millimetres) on
    /// /camera/depth/image_rect_raw and sensor_msgs/msg/CameraInfo on /camera/depth/camera_info
    /// (for `replay --camera-info` into `serve --camera-info`). Implies --organized.
    #[arg(long)]
    pub depth_images: bool,
    /// Rerun a saved `scenario.toml` (the options above then override its values).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["sensor", "trajectory"])]
    pub scenario: Option<PathBuf>,
}

/// How `simulate` writes the frames.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Pcd,
    Mcap,
}

/// The ROS frame ids the sensors' drivers use.
fn sensor_frame_id(sensor: Sensor) -> &'static str {
    match sensor {
        Sensor::Cube1 => "lidar",
        Sensor::D435i => "camera_depth_optical_frame",
    }
}

/// `--scene random`.
fn is_random(args: &Args) -> bool {
    args.scene.as_deref() == Some(Path::new("random"))
}

/// The scenario, and for a random scene the configuration drawn with it.
fn build_scenario(args: &Args) -> anyhow::Result<(Scenario, Option<startrack::Config>)> {
    if is_random(args) {
        let sensor = args
            .sensor
            .context("--scene random needs --sensor (its mount and range depend on it)")?;
        anyhow::ensure!(
            args.trajectory.is_none(),
            "--scene random draws its own path: leave out --trajectory"
        );
        let seed = args.seed.unwrap_or(0);
        let scene = startrack::sim::random_scene(sensor, seed)?;
        let mut s = scene.scenario;
        let mut config = scene.config;
        if let Some(n) = args.robots {
            // The area follows the paths here (scene_config), so none constrains them.
            s = startrack::sim::with_crossing_robots(s, None, n, seed)?;
            let robot = s.robot.model()?;
            config = startrack::sim::scene_config(&s, &robot);
            config.target.max_robots = n;
        }
        adjust(&mut s, args)?;
        return Ok((s, Some(config)));
    }
    let mut s = match (&args.scenario, args.sensor, &args.trajectory) {
        (Some(path), _, _) => Scenario::load(path)?,
        (None, Some(sensor), None) if args.robots.is_some() => {
            Scenario::preset(sensor, Trajectory::straight())
        }
        (None, Some(sensor), Some(t)) => {
            let traj = match Trajectory::preset(t) {
                Some(traj) => traj,
                None => Trajectory::load(Path::new(t)).with_context(|| {
                    format!("--trajectory `{t}` is neither `straight`, `turn`, `corner` nor a readable file")
                })?,
            };
            Scenario::preset(sensor, traj)
        }
        _ => anyhow::bail!("give --sensor and --trajectory, or --scenario"),
    };
    if let Some(seed) = args.seed {
        s.seed = seed;
    }
    if let Some(path) = &args.scene {
        s.scene = Scene::load(path)?;
    }
    let mut config = None;
    if let Some(n) = args.robots {
        // The preset's area is the paper's room: the paths are drawn in the whole view, and the
        // configuration's area around them (as for a random scene).
        s = startrack::sim::with_crossing_robots(s, None, n, args.seed.unwrap_or(0))?;
        let mut c = startrack::sim::scene_config(&s, &s.robot.model()?);
        c.target.max_robots = n;
        config = Some(c);
    }
    adjust(&mut s, args)?;
    Ok((s, config))
}

/// The options that change any scenario: duration, resolution, organized clouds, a person (drawn
/// last, for the final duration and paths).
fn adjust(s: &mut Scenario, args: &Args) -> anyhow::Result<()> {
    if let Some(d) = args.duration_s {
        s.duration_s = d;
    }
    if let Some(r) = args.resolution {
        s.stereo = StereoModel {
            organized: s.stereo.organized,
            ..StereoModel::at(r)
        };
    }
    if args.organized || args.depth_images {
        s.stereo.organized = true;
    }
    if args.depth_images {
        anyhow::ensure!(
            args.format == Format::Mcap && s.sensor.kind == Sensor::D435i,
            "--depth-images records a depth camera's images: it needs --format mcap and the d435i"
        );
    }
    if args.person {
        *s = startrack::sim::with_person(s.clone(), s.seed)?;
    }
    s.validate()?;
    Ok(())
}

/// One simulated frame as `run` collects it: its stamp row, every robot's truth, and the cloud
/// when it goes to the MCAP rather than a file.
type SimulatedFrame = (StampRow, Vec<TruthRow>, Option<startrack::PointCloud>);

/// The truth as Odometry: pose and twist in the floor frame, no covariance (it is exact);
/// `child_frame_id` names the robot: `robot` when it is the only one, else `robot_<id>`.
fn truth_odometry(t: &TruthRow, robots: usize) -> OdometryData {
    OdometryData {
        x_m: t.x_m,
        y_m: t.y_m,
        heading_rad: t.heading_rad,
        vx_mps: t.vx_mps,
        vy_mps: t.vy_mps,
        yaw_rate_rps: 0.0,
        position_cov_m2: None,
        child_frame_id: if robots == 1 {
            "robot".into()
        } else {
            format!("robot_{}", t.robot_id)
        },
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (scenario, config) = build_scenario(&args)?;
    let sim = Simulator::new(&scenario).context("preparing the simulation")?;
    let frames_dir = args.out.join("frames");
    let dir = if args.format == Format::Pcd {
        &frames_dir
    } else {
        &args.out
    };
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut mcap = match args.format {
        Format::Pcd => None,
        Format::Mcap => Some(McapRecorder::create(&args.out.join("run.mcap"))?),
    };
    let frame_id = sensor_frame_id(scenario.sensor.kind);
    let scenario_path = args.out.join("scenario.toml");
    std::fs::write(&scenario_path, scenario.to_toml())
        .with_context(|| format!("writing {}", scenario_path.display()))?;
    if let Some(config) = &config {
        let path = args.out.join("config.toml");
        std::fs::write(&path, config.to_toml())
            .with_context(|| format!("writing {}", path.display()))?;
    }

    let n = sim.frame_count();
    let robots = scenario.robots().len();
    let bar = if std::io::stderr().is_terminal() {
        indicatif::ProgressBar::new(n as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    // Frames in parallel batches, each file written by the thread that made it; the rows are kept
    // in frame order.
    let mut truth: Vec<TruthRow> = Vec::with_capacity(n);
    let mut stamps: Vec<StampRow> = Vec::with_capacity(n);
    let batch = 32;
    for start in (0..n).step_by(batch) {
        let rows: Vec<anyhow::Result<SimulatedFrame>> = (start..(start + batch).min(n))
            .into_par_iter()
            .map(|i| {
                let (frame, row) = sim.frame_all(i);
                let file = format!("{i:06}.pcd");
                let cloud = match args.format {
                    Format::Pcd => {
                        startrack::io::write_pcd(&frames_dir.join(&file), &frame.cloud)?;
                        None
                    }
                    Format::Mcap => Some(frame.cloud),
                };
                let stamp = StampRow {
                    file,
                    stamp_s: frame.stamp_s,
                };
                Ok((stamp, row, cloud))
            })
            .collect();
        for r in rows {
            let (s, t, cloud) = r?;
            if let (Some(m), Some(cloud)) = (&mut mcap, cloud) {
                if args.depth_images {
                    let st = &scenario.stereo;
                    let (width, depth_mm) = startrack::io::depth_image_mm(&cloud)
                        .map_err(|e| anyhow::anyhow!("the frame at {} s: {e}", s.stamp_s))?;
                    m.write_camera_info(
                        topics::CAMERA_INFO,
                        frame_id,
                        s.stamp_s,
                        (st.width_px, st.height_px),
                        [st.fx_px, st.fy_px, st.cx_px, st.cy_px],
                    )?;
                    m.write_depth_image(
                        topics::DEPTH_IMAGE,
                        frame_id,
                        s.stamp_s,
                        width,
                        &depth_mm,
                    )?;
                } else {
                    m.write_cloud(topics::POINTS, frame_id, s.stamp_s, &cloud)?;
                }
                // Every robot's truth on /truth, by robot id.
                for row in &t {
                    m.write_odometry(
                        topics::TRUTH,
                        "floor",
                        row.stamp_s,
                        &truth_odometry(row, robots),
                    )?;
                }
            }
            stamps.push(s);
            truth.extend(t);
        }
        bar.inc((n - start).min(batch) as u64);
    }
    bar.finish_and_clear();
    if let Some(m) = mcap {
        m.finish()?;
    } else {
        write_timestamps(&args.out.join("timestamps.csv"), &stamps)?;
    }
    write_truth(&args.out.join("truth.csv"), &truth)?;
    if !scenario.people.is_empty() {
        let rows: Vec<_> = (0..n).flat_map(|i| sim.people_at(i)).collect();
        write_people(&args.out.join("person.csv"), &rows)?;
        for (k, person) in scenario.people.iter().enumerate() {
            let frames = rows.iter().filter(|r| r.person_id == k as u32).count();
            match startrack::sim::person_approach(&scenario, person, 0) {
                Some((d, t)) => outln!(
                    "person {k}: {:.2} m tall at {:.2} m/s, in {frames} frames, closest to robot 0 {d:.2} m at {t:.1} s",
                    person.height_m,
                    person.speed_mps
                ),
                None => outln!("person {k}: not in the room during the run"),
            }
        }
    }
    let visible = truth.iter().filter(|t| t.visible_points >= 50).count();
    if robots == 1 {
        outln!(
            "{} frames of {} / {} in {} ({} with ≥ 50 robot points)",
            n,
            scenario.sensor.kind,
            scenario.trajectory.name,
            args.out.display(),
            visible
        );
    } else {
        outln!(
            "{} frames of {} with {robots} robots in {} ({} robot frames of {} with ≥ 50 robot points)",
            n,
            scenario.sensor.kind,
            args.out.display(),
            visible,
            truth.len()
        );
        for c in startrack::sim::crossings(&scenario) {
            outln!(
                "robots {} and {} cross at {:.0}°, closest {:.2} m at {:.1} s",
                c.robots[0],
                c.robots[1],
                c.angle_deg,
                c.closest_m,
                c.time_s
            );
        }
    }
    Ok(())
}
