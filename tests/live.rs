//! `serve` and `replay` end to end on Zenoh (cargo feature `zenoh`): peers on loopback, no router,
//! multicast scouting off. A simulated run is recorded to MCAP, replayed into `serve`, and a
//! subscriber in this process decodes what `serve` publishes: the tracks must be the library
//! pipeline's on the frames `serve` processed, which with `--lossless` are all of them. A depth
//! camera's stream (Image + CameraInfo, from a simulated D435i run) goes the same way.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use startrack::io::{McapRecorder, OpenOptions, Recorder};
use startrack::live::transport::{RosNode, SessionOptions, open_session};
use startrack::live::{OdometryMessage, PolygonMessage, Status, Topic, messages, topics, types};
use startrack::sim::{self, Scenario, Trajectory};
use startrack::{Config, Pipeline, RobotModel, Sensor};

/// What is recorded, replayed and served.
struct Input {
    sensor: Sensor,
    /// Writes the recording; returns its frame count.
    record: fn(&Path) -> usize,
    /// `serve`'s input flags, and `replay`'s output flags to match.
    serve: &'static [&'static str],
    replay: &'static [&'static str],
}

/// A Cube 1 run's PointCloud2 frames.
const CUBE1_CLOUDS: Input = Input {
    sensor: Sensor::Cube1,
    record,
    serve: &["--sensor", "cube1", "--input", "/points"],
    replay: &[],
};

const DEPTH_IMAGE: &str = "/camera/depth/image_rect_raw";
const CAMERA_INFO: &str = "/camera/depth/camera_info";

/// A D435i run's depth images with their camera info.
const D435I_DEPTH: Input = Input {
    sensor: Sensor::D435i,
    record: record_depth,
    serve: &[
        "--sensor",
        "d435i",
        "--input",
        DEPTH_IMAGE,
        "--camera-info",
        CAMERA_INFO,
    ],
    replay: &["--output", DEPTH_IMAGE, "--camera-info", CAMERA_INFO],
};

/// A short simulated Cube 1 run as an MCAP of PointCloud2 frames; returns the frame count.
fn record(path: &Path) -> usize {
    let scenario = Scenario {
        duration_s: 3.0,
        ..Scenario::preset(Sensor::Cube1, Trajectory::straight())
    };
    let mut rec = McapRecorder::create(path).unwrap();
    let mut n = 0;
    for (frame, _truth) in sim::run(&scenario).unwrap() {
        // The first stamp is zero: serve must take it as time zero, as `track` does.
        rec.write_cloud("/points", "lidar", frame.stamp_s, &frame.cloud)
            .unwrap();
        n += 1;
    }
    rec.finish().unwrap();
    n
}

/// A short simulated D435i run as an MCAP of depth images (16UC1, the simulator's millimetres)
/// and their CameraInfo, as the camera's ROS driver publishes them; returns the frame count.
fn record_depth(path: &Path) -> usize {
    let mut scenario = Scenario {
        duration_s: 1.5,
        ..Scenario::preset(Sensor::D435i, Trajectory::straight())
    };
    // Invalid pixels kept (NaN), so each frame is the full image grid.
    scenario.stereo.organized = true;
    let m = scenario.stereo.clone();
    let mut rec = McapRecorder::create(path).unwrap();
    let mut n = 0;
    for (frame, _truth) in sim::run(&scenario).unwrap() {
        let (width, depth_mm) = startrack::io::depth_image_mm(&frame.cloud).unwrap();
        let frame_id = "camera_depth_optical_frame";
        rec.write_camera_info(
            CAMERA_INFO,
            frame_id,
            frame.stamp_s,
            (m.width_px, m.height_px),
            [m.fx_px, m.fy_px, m.cx_px, m.cy_px],
        )
        .unwrap();
        rec.write_depth_image(DEPTH_IMAGE, frame_id, frame.stamp_s, width, &depth_mm)
            .unwrap();
        n += 1;
    }
    rec.finish().unwrap();
    n
}

/// `startrack track`'s tracks on the recording's frames whose stamps `keep` accepts: per track with
/// an estimate, (stamp in ns, x, y).
fn offline_tracks(sensor: Sensor, path: &Path, keep: impl Fn(i64) -> bool) -> Vec<(i64, f64, f64)> {
    let config = Config::preset(sensor);
    let mut pipeline = Pipeline::new(&config, &RobotModel::turtlebot4()).unwrap();
    let options = OpenOptions {
        rate_hz: config.sensor.rate_hz,
        topic: None,
    };
    let mut out = Vec::new();
    for frame in startrack::io::open(path, &options).unwrap() {
        let frame = frame.unwrap();
        let stamp_ns = (frame.stamp_s * 1e9).round() as i64;
        if !keep(stamp_ns) {
            continue;
        }
        let o = pipeline.step(&frame, &mut ()).unwrap();
        for t in o.track_rows() {
            if let Some(e) = &t.estimate {
                out.push((stamp_ns, e.position().x, e.position().y));
            }
        }
    }
    out
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn spawn(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_startrack"))
        .args(args)
        .env_remove("ROS_DOMAIN_ID")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the startrack binary runs")
}

fn stderr_of(child: Child) -> (bool, String) {
    let out = child.wait_with_output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// What a subscriber in this process has received from `serve`.
#[derive(Default)]
struct Heard {
    tracks: Vec<OdometryMessage>,
    contours: Vec<PolygonMessage>,
    statuses: Vec<Status>,
}

/// Waits (a guard against a hang, not a timing test) until `done` holds.
fn wait_for(what: &str, limit_s: u64, mut done: impl FnMut() -> bool) {
    let start = Instant::now();
    while !done() {
        assert!(
            start.elapsed() < Duration::from_secs(limit_s),
            "no {what} after {limit_s} s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

struct Run {
    heard: Heard,
    serve_stderr: String,
    tracks_csv: PathBuf,
    frames: usize,
    recording: PathBuf,
    _dir: tempfile::TempDir,
}

/// Records `input`, starts `serve` (with `serve_flags`), subscribes, replays (with
/// `replay_flags`), waits until every frame that came in is accounted for, and stops `serve` with
/// SIGTERM.
fn run(input: &Input, domain: &str, serve_flags: &[&str], replay_flags: &[&str]) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let recording = dir.path().join("run.mcap");
    let frames = (input.record)(&recording);
    let out = dir.path().join("served");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out_s = out.to_str().unwrap();
    let mut args = vec!["serve"];
    args.extend_from_slice(input.serve);
    args.extend_from_slice(&[
        "--listen",
        endpoint.as_str(),
        "--domain",
        domain,
        "--out",
        out_s,
    ]);
    args.extend_from_slice(serve_flags);
    let serve = spawn(&args);

    let session = open_session(&SessionOptions {
        connect: vec![endpoint.clone()],
        ..SessionOptions::default()
    })
    .unwrap();
    let mut node = RosNode::new(session, domain.parse().unwrap(), "listener", "").unwrap();
    let heard = Arc::new(Mutex::new(Heard::default()));
    let h = Arc::clone(&heard);
    let _tracks = node
        .subscribe(
            &Topic::new(topics::TRACK).unwrap(),
            &types::ODOMETRY,
            move |r| {
                let m = OdometryMessage::decode(&r.bytes()).unwrap();
                assert!(r.attachment.is_some());
                h.lock().unwrap().tracks.push(m);
            },
        )
        .unwrap();
    let h = Arc::clone(&heard);
    let _contours = node
        .subscribe(
            &Topic::new(topics::CONTOUR).unwrap(),
            &types::POLYGON_STAMPED,
            move |r| {
                h.lock()
                    .unwrap()
                    .contours
                    .push(PolygonMessage::decode(&r.bytes()).unwrap())
            },
        )
        .unwrap();
    let h = Arc::clone(&heard);
    let _status = node
        .subscribe(
            &Topic::new(topics::STATUS).unwrap(),
            &types::STRING,
            move |r| {
                let json = messages::decode_string(&r.bytes()).unwrap();
                h.lock()
                    .unwrap()
                    .statuses
                    .push(serde_json::from_str(&json).unwrap());
            },
        )
        .unwrap();
    // A status proves the path serve -> this subscriber before any frame is sent.
    wait_for("status from serve", 30, || {
        !heard.lock().unwrap().statuses.is_empty()
    });

    let mut args = vec![
        "replay",
        recording.to_str().unwrap(),
        "--connect",
        endpoint.as_str(),
        "--domain",
        domain,
    ];
    args.extend_from_slice(input.replay);
    args.extend_from_slice(replay_flags);
    let (ok, replay_stderr) = stderr_of(spawn(&args));
    assert!(ok, "replay failed: {replay_stderr}");
    assert!(
        replay_stderr.contains(&format!("published {frames} frames")),
        "{replay_stderr}"
    );
    // Every frame in is processed, dropped or rejected, and nothing waits, in a status sent at least
    // a second after replay ended (the second status after that), so not an earlier one.
    let statuses_at_end = heard.lock().unwrap().statuses.len();
    wait_for("settled status", 60, || {
        let h = heard.lock().unwrap();
        h.statuses.len() >= statuses_at_end + 2
            && h.statuses.last().is_some_and(|s| {
                s.queued == 0
                    && s.frames_in > 0
                    && s.frames_processed + s.frames_dropped + s.frames_rejected == s.frames_in
            })
    });
    let pid = serve.id().to_string();
    let killed = Command::new("kill").args(["-TERM", &pid]).status().unwrap();
    assert!(killed.success());
    let (ok, serve_stderr) = stderr_of(serve);
    assert!(ok, "serve did not end cleanly on SIGTERM: {serve_stderr}");
    node.close().unwrap();
    let heard = std::mem::take(&mut *heard.lock().unwrap());
    Run {
        heard,
        serve_stderr,
        tracks_csv: out.join("tracks.csv"),
        frames,
        recording,
        _dir: dir,
    }
}

/// The published tracks equal `want`: same stamps in order, positions within 1e-9 m, each with
/// its contour.
fn assert_same_tracks(heard: &Heard, want: &[(i64, f64, f64)]) {
    assert_eq!(heard.tracks.len(), want.len());
    assert_eq!(heard.contours.len(), want.len());
    for ((m, c), &(stamp_ns, x, y)) in heard.tracks.iter().zip(&heard.contours).zip(want) {
        assert_eq!(m.stamp_ns, stamp_ns);
        assert_eq!(c.stamp_ns, stamp_ns);
        assert_eq!(m.frame_id, "floor");
        assert!(
            (m.position_m[0] - x).abs() <= 1e-9,
            "{} vs {x}",
            m.position_m[0]
        );
        assert!(
            (m.position_m[1] - y).abs() <= 1e-9,
            "{} vs {y}",
            m.position_m[1]
        );
        assert!(c.points_m.len() >= 3);
    }
}

/// The stamps (ns) of the frames `serve` processed, from its tracks.csv.
fn processed_stamps(tracks_csv: &Path) -> Vec<i64> {
    let rows = startrack::runfiles::read_tracks(tracks_csv).unwrap();
    rows.iter()
        .map(|r| (r.stamp_s * 1e9).round() as i64)
        .collect()
}

#[test]
fn lossless_serve_publishes_the_tracks_track_gives() {
    let run = run(
        &CUBE1_CLOUDS,
        "41",
        &["--lossless"],
        &["--lossless", "--rate", "0"],
    );
    let last = run.heard.statuses.last().unwrap();
    assert_eq!(last.frames_in, run.frames as u64);
    assert_eq!(last.frames_processed, run.frames as u64);
    assert_eq!(last.frames_dropped, 0);
    assert_eq!(last.frames_rejected, 0);
    let want = offline_tracks(CUBE1_CLOUDS.sensor, &run.recording, |_| true);
    assert!(want.len() > run.frames / 2, "{} tracks", want.len());
    assert_same_tracks(&run.heard, &want);
    assert_eq!(processed_stamps(&run.tracks_csv).len(), run.frames);
    assert!(
        run.serve_stderr.contains(&format!(
            "{0} frames in, {0} processed, 0 dropped",
            run.frames
        )),
        "{}",
        run.serve_stderr
    );
    // The summary's per-frame costs, for the record (`--nocapture`).
    eprintln!("{}", run.serve_stderr);
}

#[test]
fn latest_only_serve_counts_drops_and_tracks_the_frames_it_took() {
    let run = run(&CUBE1_CLOUDS, "42", &[], &["--rate", "4"]);
    let last = run.heard.statuses.last().unwrap();
    assert!(last.frames_in <= run.frames as u64);
    assert_eq!(last.frames_rejected, 0);
    let processed = processed_stamps(&run.tracks_csv);
    assert_eq!(processed.len() as u64, last.frames_processed);
    assert_eq!(last.frames_processed + last.frames_dropped, last.frames_in);
    // Each published track is what `track` gives on the frames serve processed.
    let want = offline_tracks(CUBE1_CLOUDS.sensor, &run.recording, |ns| {
        processed.contains(&ns)
    });
    assert_same_tracks(&run.heard, &want);
    eprintln!(
        "latest-only at 4x: {} frames in, {} processed, {} dropped",
        last.frames_in, last.frames_processed, last.frames_dropped
    );
}

#[test]
fn served_depth_images_give_the_tracks_track_gives() {
    let run = run(
        &D435I_DEPTH,
        "43",
        &["--lossless"],
        &["--lossless", "--rate", "0"],
    );
    let last = run.heard.statuses.last().unwrap();
    assert_eq!(last.frames_in, run.frames as u64);
    assert_eq!(last.frames_processed, run.frames as u64);
    assert_eq!(last.frames_rejected, 0);
    assert_eq!(last.images_unpaired, 0);
    // `track` reads the same recording's images through the same deprojection.
    let want = offline_tracks(D435I_DEPTH.sensor, &run.recording, |_| true);
    assert!(
        want.len() >= 5,
        "{} tracks in {} frames",
        want.len(),
        run.frames
    );
    assert_same_tracks(&run.heard, &want);
    eprintln!("{}", run.serve_stderr);
}

/// A Zenoh router in this process listening on `endpoint`, multicast scouting off, as rmw_zenoh's
/// `rmw_zenohd` runs on a host.
fn router(endpoint: &str) -> zenoh::Session {
    use zenoh::Wait;
    let mut config = zenoh::Config::default();
    config.insert_json5("mode", "\"router\"").unwrap();
    config
        .insert_json5("listen/endpoints", &format!("[\"{endpoint}\"]"))
        .unwrap();
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    zenoh::open(config).wait().unwrap()
}

/// A simulated Cube 1 run split in two recordings, the second going on where the first ends;
/// returns their frame counts.
fn record_halves(first: &Path, second: &Path) -> (usize, usize) {
    let scenario = Scenario {
        duration_s: 2.0,
        ..Scenario::preset(Sensor::Cube1, Trajectory::straight())
    };
    let frames: Vec<_> = sim::run(&scenario).unwrap().map(|(f, _)| f).collect();
    let half = frames.len() / 2;
    for (path, part) in [(first, &frames[..half]), (second, &frames[half..])] {
        let mut rec = McapRecorder::create(path).unwrap();
        for f in part {
            rec.write_cloud("/points", "lidar", f.stamp_s, &f.cloud)
                .unwrap();
        }
        rec.finish().unwrap();
    }
    (half, frames.len() - half)
}

/// `serve` and the nodes around it know only a router (as under rmw_zenoh); the router restarts
/// between two replays. The test's listener is a Zenoh client, whose samples can only come
/// through the router, and the second replay starts after the restart, knowing only the new
/// router: it finds `serve`'s subscription, and the listener hears `serve` again, only if `serve`
/// has reconnected to it.
#[test]
fn serve_reconnects_when_the_router_restarts() {
    use zenoh::Wait;
    let dir = tempfile::tempdir().unwrap();
    let (first, second) = (
        dir.path().join("first.mcap"),
        dir.path().join("second.mcap"),
    );
    let (n1, n2) = record_halves(&first, &second);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let domain = "44";
    let old_router = router(&endpoint);
    let out = dir.path().join("served");
    let serve = spawn(&[
        "serve",
        "--sensor",
        "cube1",
        "--input",
        "/points",
        "--connect",
        &endpoint,
        "--domain",
        domain,
        "--lossless",
        "--out",
        out.to_str().unwrap(),
    ]);

    let mut config = zenoh::Config::default();
    config.insert_json5("mode", "\"client\"").unwrap();
    config
        .insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]"))
        .unwrap();
    let session = zenoh::open(config).wait().unwrap();
    let mut node = RosNode::new(session, domain.parse().unwrap(), "listener", "").unwrap();
    let statuses: Arc<Mutex<Vec<Status>>> = Arc::default();
    let heard = Arc::clone(&statuses);
    let _status = node
        .subscribe(
            &Topic::new(topics::STATUS).unwrap(),
            &types::STRING,
            move |r| {
                let json = messages::decode_string(&r.bytes()).unwrap();
                heard
                    .lock()
                    .unwrap()
                    .push(serde_json::from_str(&json).unwrap());
            },
        )
        .unwrap();
    let processed = |n: usize| {
        let statuses = &statuses;
        move || {
            statuses
                .lock()
                .unwrap()
                .last()
                .is_some_and(|s| s.frames_processed == n as u64)
        }
    };
    let replay = |recording: &Path| {
        let (ok, err) = stderr_of(spawn(&[
            "replay",
            recording.to_str().unwrap(),
            "--connect",
            &endpoint,
            "--domain",
            domain,
            "--lossless",
            "--rate",
            "0",
            "--wait-s",
            "60",
        ]));
        assert!(ok, "replay failed: {err}");
    };
    wait_for("status through the router", 30, || {
        !statuses.lock().unwrap().is_empty()
    });
    replay(&first);
    wait_for("the first half processed", 60, processed(n1));

    old_router.close().wait().unwrap();
    drop(old_router);
    let heard_before = statuses.lock().unwrap().len();
    let _new_router = router(&endpoint);
    // Statuses again, through the new router.
    wait_for("status through the new router", 60, || {
        statuses.lock().unwrap().len() > heard_before + 1
    });
    replay(&second);
    wait_for("the second half processed", 60, processed(n1 + n2));

    let killed = Command::new("kill")
        .args(["-TERM", &serve.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let (ok, serve_stderr) = stderr_of(serve);
    assert!(ok, "serve did not end cleanly on SIGTERM: {serve_stderr}");
    let s = statuses.lock().unwrap().last().cloned().unwrap();
    assert_eq!(
        (s.frames_in, s.frames_rejected, s.frames_dropped),
        ((n1 + n2) as u64, 0, 0)
    );
    assert_eq!(processed_stamps(&out.join("tracks.csv")).len(), n1 + n2);
    node.close().unwrap();
}
