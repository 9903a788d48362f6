//! The demo's fused rows: per trajectory, the Cube 1's and the D435i's contours of the two single
//! runs (no second simulation or detection) fused into one world-frame track, once with the
//! simulator's known sensor poses and once with the D435i's floor frame calibrated from the two
//! tracks (`startrack calibrate`); scored against the truth in the world frame.

use std::path::Path;

use anyhow::Context;
use serde::Serialize;
use startrack::eval::align::Se2;
use startrack::eval::odometry::AlignOptions;
use startrack::eval::{self, EvalOptions, Metrics};
use startrack::fusion::simulated::truth_to_world;
use startrack::fusion::{self, Extrinsics, FusedStep, FusedTracker, FusionSensor};
use startrack::plot::{self, FramePoints, TrackingFigure};
use startrack::runfiles::{self, TrackRow, TracksWriter, TruthRow};
use startrack::{Config, RobotModel, Sensor};

use super::run::Measured;

/// One sensor's single run, as the fused rows need it.
pub struct SensorRun<'a> {
    pub sensor: Sensor,
    pub measured: &'a [Measured],
    /// Truth in the sensor's (true) floor frame.
    pub truth: &'a [TruthRow],
    pub tracks: &'a [TrackRow],
    /// The sensor's true pose in the world, and its true floor frame there.
    pub world_from_sensor: nalgebra::Isometry3<f64>,
    pub true_world_from_floor: Se2,
    /// The robot the simulator rendered (as built): what the fused track is scored against.
    pub built: &'a RobotModel,
}

/// A fused row of the demo.
#[derive(Debug, Clone, Serialize)]
pub struct FusedSummary {
    pub sensors: String,
    pub trajectory: String,
    /// `known` (the simulator's poses) or `calibrated`.
    pub extrinsics: String,
    pub frames: usize,
    pub late_frames: usize,
    /// Frames with a track update (status `tracking`) per second of the track's span.
    pub updates_hz: Option<f64>,
    pub position_rmse_m: Option<f64>,
    pub mean_nees: Option<f64>,
    /// The calibrated D435i floor frame's error against the simulator's: metres and degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration_error_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration_error_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration_residual_m: Option<f64>,
    pub metrics: Metrics,
    pub dir: String,
}

/// Track updates per second: `tracking` rows over the span from the first to the last.
pub fn updates_hz(tracks: &[TrackRow]) -> Option<f64> {
    let t: Vec<f64> = tracks
        .iter()
        .filter(|r| r.status == startrack::TrackStatus::Tracking)
        .map(|r| r.stamp_s)
        .collect();
    let span = t.last()? - t.first()?;
    (span > 0.0).then(|| (t.len() - 1) as f64 / span)
}

/// The fused rows of one trajectory: known extrinsics, then calibrated ones. `runs` holds the Cube
/// first (the reference of the calibration), then the D435i.
pub fn fused_rows(
    out: &Path,
    trajectory: &str,
    runs: &[SensorRun; 2],
    robot: &RobotModel,
) -> anyhow::Result<Vec<FusedSummary>> {
    let known: Vec<Se2> = runs
        .iter()
        .map(|r| {
            let floor = r
                .measured
                .first()
                .map(|m| m.floor)
                .context("a run without frames")?;
            Ok(Extrinsics::WorldFromSensor(r.world_from_sensor)
                .world_from_floor(&floor)
                .0)
        })
        .collect::<anyhow::Result<_>>()?;
    let mut rows = vec![fuse(out, trajectory, runs, &known, "known", robot)?];
    // The D435i's floor frame from the two tracks, the Cube's from its known pose. The simulated
    // sensors share one clock: the offset is bounded to 0 (on `straight` an offset and a shift
    // along the path cannot be told apart).
    let options = AlignOptions {
        max_time_offset_s: 0.0,
        ..AlignOptions::default()
    };
    let c = fusion::calibrate(runs[0].tracks, runs[1].tracks, &known[0], &options)
        .map_err(anyhow::Error::msg)
        .with_context(|| format!("calibrating the D435i on {trajectory}"))?;
    let truth = runs[1].true_world_from_floor;
    let mut row = fuse(
        out,
        trajectory,
        runs,
        &[known[0], c.world_from_floor],
        "calibrated",
        robot,
    )?;
    row.calibration_error_m = Some(
        (c.world_from_floor.t_m[0] - truth.t_m[0]).hypot(c.world_from_floor.t_m[1] - truth.t_m[1]),
    );
    let dyaw = c.world_from_floor.yaw_rad - truth.yaw_rad;
    row.calibration_error_deg = Some(dyaw.sin().atan2(dyaw.cos()).abs().to_degrees());
    row.calibration_residual_m = Some(c.residual_rms_m);
    rows.push(row);
    Ok(rows)
}

fn fuse(
    out: &Path,
    trajectory: &str,
    runs: &[SensorRun; 2],
    world_from_floor: &[Se2],
    extrinsics: &str,
    robot: &RobotModel,
) -> anyhow::Result<FusedSummary> {
    let dir_name = format!("cube1+d435i_{trajectory}_{extrinsics}");
    let dir = out.join(&dir_name);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let configs: Vec<Config> = runs.iter().map(|r| Config::preset(r.sensor)).collect();
    let specs: Vec<FusionSensor> = configs
        .iter()
        .map(|c| FusionSensor {
            sigma_m_m: c.tracker.sigma_m_m,
        })
        .collect();
    let mut tracker = FusedTracker::new(&configs[0].tracker, robot, &specs)?;
    let tracks_path = dir.join("tracks.csv");
    let mut writer = TracksWriter::create(&tracks_path, configs[0].tracker.test_angle_count())
        .with_context(|| format!("creating {}", tracks_path.display()))?;
    let (mut truth, mut measurements) = (Vec::new(), Vec::new());
    let mut next = [0usize; 2];
    // Both runs' frames in stamp order, the Cube first on a tie.
    while let Some(k) = (0..2)
        .filter(|&k| next[k] < runs[k].measured.len())
        .min_by(|&a, &b| {
            runs[a].measured[next[a]]
                .stamp_s
                .total_cmp(&runs[b].measured[next[b]].stamp_s)
        })
    {
        let i = next[k];
        next[k] += 1;
        let m = &runs[k].measured[i];
        let step = tracker.step(
            k,
            m.stamp_s,
            &world_from_floor[k],
            &m.contour.points,
            &m.contour.noise,
        )?;
        if let FusedStep::Taken {
            output,
            points_world,
        } = step
        {
            writer
                .write(&output)
                .with_context(|| format!("writing {}", tracks_path.display()))?;
            let row = runs[k].truth.get(i).context("a frame without truth")?;
            truth.push(TruthRow {
                frame: output.frame,
                ..truth_to_world(row, &runs[k].true_world_from_floor)
            });
            measurements.push(points_world.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>());
        }
    }
    writer
        .flush()
        .with_context(|| format!("writing {}", tracks_path.display()))?;
    let truth_path = dir.join("truth.csv");
    runfiles::write_truth(&truth_path, &truth)?;
    let tracks = runfiles::read_tracks(&tracks_path)?;
    let eval_options = EvalOptions::default();
    // Scored against the robot as built, as the single runs are; the tracker has its description.
    let built = runs[0].built;
    let (metrics, series) = eval::evaluate_series(&truth, &tracks, None, built, &eval_options)?;
    let eval_path = dir.join("eval.json");
    let text = serde_json::to_string_pretty(&metrics).context("serialising the metrics")?;
    std::fs::write(&eval_path, text + "\n")
        .with_context(|| format!("writing {}", eval_path.display()))?;
    let title = format!("Cube 1 + D435i ({extrinsics} extrinsics), {trajectory}, world frame");
    let points: Vec<FramePoints> = measurements
        .iter()
        .enumerate()
        .map(|(frame, points_m)| FramePoints { frame, points_m })
        .collect();
    plot::plot_tracking(
        &dir.join("tracking.svg"),
        &TrackingFigure {
            title: &title,
            truth: &truth,
            tracks: &tracks,
            measurements: &points,
            robot: built,
            show_frames: &[],
            contour: eval_options.contour,
        },
    )?;
    plot::plot_errors(&dir.join("errors.svg"), &title, &series)?;
    Ok(FusedSummary {
        sensors: "cube1+d435i".into(),
        trajectory: trajectory.into(),
        extrinsics: extrinsics.into(),
        frames: metrics.frames,
        late_frames: tracker.late_frames().iter().sum(),
        updates_hz: updates_hz(&tracks),
        position_rmse_m: metrics.position_rmse_m,
        mean_nees: metrics.mean_nees,
        calibration_error_m: None,
        calibration_error_deg: None,
        calibration_residual_m: None,
        metrics,
        dir: dir_name,
    })
}

/// The fused rows beside the single sensors' as a Markdown table, RMSE in millimetres.
pub fn table(singles: &[(Sensor, &str, &Metrics, Option<f64>)], fused: &[FusedSummary]) -> String {
    let mm = |v: Option<f64>| v.map_or("–".into(), |v| format!("{:.2} mm", 1e3 * v));
    let hz = |v: Option<f64>| v.map_or("–".into(), |v| format!("{v:.1}"));
    let mut s = String::from(
        "| sensors | trajectory | extrinsics | frames | updates/s | position RMSE | mean NEES | calibration error |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    for (sensor, trajectory, m, rate) in singles {
        s += &format!(
            "| {sensor} | {trajectory} | – | {} | {} | {} | {} | |\n",
            m.frames,
            hz(*rate),
            mm(m.position_rmse_m),
            m.mean_nees.map_or("–".into(), |v| format!("{v:.2}")),
        );
    }
    for f in fused {
        let cal = match (f.calibration_error_m, f.calibration_error_deg) {
            (Some(m), Some(d)) => format!(
                "{:.2} mm, {d:.3}° (residual {})",
                1e3 * m,
                mm(f.calibration_residual_m)
            ),
            _ => String::new(),
        };
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {cal} |\n",
            f.sensors,
            f.trajectory,
            f.extrinsics,
            f.frames,
            hz(f.updates_hz),
            mm(f.position_rmse_m),
            f.mean_nees.map_or("–".into(), |v| format!("{v:.2}")),
        );
    }
    s
}
