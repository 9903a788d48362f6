//! Several sensors, one track: the simulated Cube 1 and D435i watching the same robot, fused in the
//! world frame by the library (`fusion::simulated`) and by `startrack track --fusion`.

use startrack::fusion::FusionFile;
use startrack::fusion::simulated::run_simulated_fused;
use startrack::sim::{Scenario, Trajectory};
use startrack::{Config, RobotModel, Sensor, TrackStatus};

use crate::cli::startrack;

fn scenarios(duration_s: f64) -> (Vec<Scenario>, Vec<Config>) {
    let sensors = [Sensor::Cube1, Sensor::D435i];
    (
        sensors
            .iter()
            .map(|&s| Scenario {
                duration_s,
                ..Scenario::preset(s, Trajectory::straight())
            })
            .collect(),
        sensors.iter().map(|&s| Config::preset(s)).collect(),
    )
}

/// The camera falls silent for 5 s and returns: the track lives on the Cube alone, on the robot,
/// and is back to the camera's accuracy after it returns; every frame is taken, none is late.
#[test]
fn the_camera_dropping_out_for_five_seconds_and_returning() {
    let (scenarios, configs) = scenarios(8.5);
    let silent = |k: usize, t: f64| k == 1 && (2.0..7.0).contains(&t);
    let run = run_simulated_fused(
        &scenarios,
        &configs,
        None,
        &RobotModel::turtlebot4(),
        |k, t| !silent(k, t),
    )
    .unwrap();
    assert_eq!(run.late, [0, 0]);
    // 8.5 s: 37 Cube frames, 256 camera frames of which 150 silent.
    assert_eq!(run.taken, [37, 106]);
    let mut worst = [0.0_f64; 3];
    for (row, truth) in run.tracks.iter().zip(&run.truth) {
        assert_eq!(row.frame, truth.frame);
        if truth.stamp_s < 1.0 {
            continue;
        }
        assert!(row.status.has_track(), "no track at {} s", row.stamp_s);
        let e = (row.x_m.unwrap() - truth.x_m).hypot(row.y_m.unwrap() - truth.y_m);
        let phase = match truth.stamp_s {
            t if t < 2.0 => 0,
            t if t < 7.0 => 1,
            _ => 2,
        };
        worst[phase] = worst[phase].max(e);
    }
    // The Cube alone tracks to about a centimetre (its own RMSE on this path is 9 mm).
    assert!(worst[1] < 0.025, "{worst:?}");
    assert!(worst[0] < 0.01 && worst[2] < 0.01, "{worst:?}");
    // Updates at both sensors' rates: more than the camera's 30 Hz where both are heard.
    let both: Vec<_> = run
        .tracks
        .iter()
        .filter(|r| r.status == TrackStatus::Tracking && (7.0..8.5).contains(&r.stamp_s))
        .collect();
    assert!(both.len() as f64 / 1.5 > 30.0, "{} updates", both.len());
}

/// `track --fusion` on two simulated recordings: one world-frame tracks.csv, each sensor's own, and
/// `calibrate` on those two recovers the camera's floor frame.
#[test]
fn track_fusion_and_calibrate_on_two_recordings() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (s, name) in [("cube1", "cube"), ("d435i", "cam")] {
        let out = startrack(&[
            "simulate",
            "--sensor",
            s,
            "--trajectory",
            "turn",
            "--duration-s",
            "2",
            "--out",
            d.join(name).to_str().unwrap(),
            "--format",
            "mcap",
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let fusion = "[[sensor]]\nname = \"cube1\"\npreset = \"cube1\"\ninput = \"cube/run.mcap\"\n\
        world_from_sensor = { translation_m = [0.0, 0.2, 1.0], rpy_deg = [-20.0, 0.0, -90.0] }\n\
        [[sensor]]\nname = \"d435i\"\npreset = \"d435i\"\n\
        world_from_sensor = { translation_m = [0.0, -0.2, 0.5], rpy_deg = [-90.0, 0.0, -90.0] }\n";
    let file = d.join("fusion.toml");
    std::fs::write(&file, fusion).unwrap();
    let out_dir = d.join("fused");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "track",
            "--fusion",
            file.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        startrack(&args)
    };
    // The camera has no input in the file.
    let out = run(&[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("\"d435i\" has no recording"),
        "{err}"
    );
    let out = run(&["--input", "cam=x"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("no sensor named \"cam\""),
        "{err}"
    );
    let cam = format!("d435i={}", d.join("cam/run.mcap").display());
    let out = run(&["--input", &cam]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("fusion.json")).unwrap())
            .unwrap();
    let frames = |name: &str| {
        startrack::runfiles::read_truth(&d.join(name).join("truth.csv"))
            .unwrap()
            .len()
    };
    let (cube_frames, cam_frames) = (frames("cube"), frames("cam"));
    assert_eq!((cube_frames, cam_frames), (9, 61));
    assert_eq!(summary[0]["taken"], cube_frames);
    assert_eq!(summary[1]["taken"], cam_frames);
    assert_eq!(summary[1]["late"], 0);
    // The camera's floor frame in the world from its pose and fitted floor: 0.2 m right of the world
    // origin, facing +x.
    let y = summary[1]["world_from_floor"]["y_m"].as_f64().unwrap();
    assert!((y + 0.2).abs() < 0.002, "{y}");
    let tracks = startrack::runfiles::read_tracks(&out_dir.join("tracks.csv")).unwrap();
    assert_eq!(tracks.len(), cube_frames + cam_frames);
    // The truth of the camera's run, in its floor frame, is 0.2 m from the world's along y.
    let truth = startrack::runfiles::read_truth(&d.join("cam/truth.csv")).unwrap();
    let last = tracks.last().unwrap();
    let t = truth.last().unwrap();
    assert!((last.stamp_s - t.stamp_s).abs() < 1e-6);
    let e = (last.x_m.unwrap() - t.x_m).hypot(last.y_m.unwrap() - (t.y_m - 0.2));
    assert!(e < 0.01, "{e} m from the truth in the world");

    let cal = d.join("cal.toml");
    let out = startrack(&[
        "calibrate",
        out_dir.join("cube1/tracks.csv").to_str().unwrap(),
        out_dir.join("d435i/tracks.csv").to_str().unwrap(),
        "--reference-floor=0,0.2,0",
        "--max-time-offset",
        "0",
        "--name",
        "d435i",
        "--write",
        cal.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let block = FusionFile::from_toml(&std::fs::read_to_string(&cal).unwrap(), &cal).unwrap();
    // Two seconds give the Cube's track 7 positions on a line: centimetres, not the 1 cm / 0.3° the
    // demo's full runs reach (tests/cli.rs).
    let f = block.sensor[0].world_from_floor.unwrap();
    assert!(
        (f.y_m + 0.2).abs() < 0.05 && f.x_m.abs() < 0.05 && f.yaw_deg.abs() < 2.0,
        "{f:?}"
    );
    assert!(block.sensor[0].world_from_sensor.is_none() && block.sensor[0].name == "d435i");
}
