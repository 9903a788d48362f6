//! `serve` and `replay` end to end on Zenoh (cargo feature `zenoh`): peers on loopback, no router,
//! multicast scouting off. A simulated run is recorded to MCAP, replayed into `serve`, and a
//! subscriber in this process decodes what `serve` publishes: the tracks must be the library
//! pipeline's on the frames `serve` processed, which with `--lossless` are all of them.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use startrack::io::{McapRecorder, OpenOptions, Recorder};
use startrack::live::transport::{RosNode, SessionOptions, open_session};
use startrack::live::{OdometryMessage, PolygonMessage, Status, Topic, messages, topics, types};
use startrack::sim::{self, Scenario, Trajectory};
use startrack::{Config, Pipeline, RobotModel, Sensor};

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

/// `startrack track`'s tracks on the recording's frames whose stamps `keep` accepts: per track with
/// an estimate, (stamp in ns, x, y).
fn offline_tracks(path: &Path, keep: impl Fn(i64) -> bool) -> Vec<(i64, f64, f64)> {
    let config = Config::preset(Sensor::Cube1);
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

/// Records, starts `serve` (with `serve_flags`), subscribes, replays (with `replay_flags`), waits
/// until every frame that came in is accounted for, and stops `serve` with SIGTERM.
fn run(domain: &str, serve_flags: &[&str], replay_flags: &[&str]) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let recording = dir.path().join("run.mcap");
    let frames = record(&recording);
    let out = dir.path().join("served");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out_s = out.to_str().unwrap();
    let mut args = vec![
        "serve",
        "--sensor",
        "cube1",
        "--input",
        "/points",
        "--listen",
        endpoint.as_str(),
        "--domain",
        domain,
        "--out",
        out_s,
    ];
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
                let m = OdometryMessage::decode(&r.payload).unwrap();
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
                    .push(PolygonMessage::decode(&r.payload).unwrap())
            },
        )
        .unwrap();
    let h = Arc::clone(&heard);
    let _status = node
        .subscribe(
            &Topic::new(topics::STATUS).unwrap(),
            &types::STRING,
            move |r| {
                let json = messages::decode_string(&r.payload).unwrap();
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
    let run = run("41", &["--lossless"], &["--lossless", "--rate", "0"]);
    let last = run.heard.statuses.last().unwrap();
    assert_eq!(last.frames_in, run.frames as u64);
    assert_eq!(last.frames_processed, run.frames as u64);
    assert_eq!(last.frames_dropped, 0);
    assert_eq!(last.frames_rejected, 0);
    let want = offline_tracks(&run.recording, |_| true);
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
    let run = run("42", &[], &["--rate", "4"]);
    let last = run.heard.statuses.last().unwrap();
    assert!(last.frames_in <= run.frames as u64);
    assert_eq!(last.frames_rejected, 0);
    let processed = processed_stamps(&run.tracks_csv);
    assert_eq!(processed.len() as u64, last.frames_processed);
    assert_eq!(last.frames_processed + last.frames_dropped, last.frames_in);
    // Each published track is what `track` gives on the frames serve processed.
    let want = offline_tracks(&run.recording, |ns| processed.contains(&ns));
    assert_same_tracks(&run.heard, &want);
    eprintln!(
        "latest-only at 4x: {} frames in, {} processed, {} dropped",
        last.frames_in, last.frames_processed, last.frames_dropped
    );
}
