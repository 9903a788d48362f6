//! `startrack serve --sensor S --input TOPIC (--connect EP | --listen EP)`: live detection and
//! tracking on Zenoh, speaking ROS 2's rmw_zenoh (docs/live.md). Subscribes to a
//! `sensor_msgs/msg/PointCloud2` topic, or with `--camera-info` to a depth `sensor_msgs/msg/Image`
//! topic and its `sensor_msgs/msg/CameraInfo`, paired by stamp; publishes each frame's tracks (`nav_msgs/msg/Odometry` on
//! /startrack/track, `geometry_msgs/msg/PolygonStamped` on /startrack/contour) and a JSON status
//! once a second on /startrack/status; ends on SIGINT or SIGTERM with a summary.
//!
//! Latency (receive → publish) is measured here, in the binary: the library reads no clock.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context;
use startrack::RobotModel;
use startrack::live::messages::encode_status;
use startrack::live::transport::{
    RosNode, SessionOptions, contiguous, header_stamp_ns, open_session,
};
use startrack::live::{FrameQueue, QueuePolicy, Server, StampPairer, Status, Topic, topics, types};
use startrack::runfiles::TracksWriter;
use zenoh::bytes::ZBytes;

use super::common::SensorArgs;

/// Where a live session connects and listens, and its ROS domain.
#[derive(clap::Args, Debug, Clone)]
pub struct NetworkArgs {
    /// Connect to a Zenoh router or peer, `tcp/HOST:7447` (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Listen for peers, `tcp/HOST:PORT` (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// A Zenoh configuration file (JSON5); --connect and --listen are added to it.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// The ROS domain (default: ROS_DOMAIN_ID, else 0).
    #[arg(long, value_name = "N")]
    pub domain: Option<u32>,
    /// Also discover peers by UDP multicast (off, as in rmw_zenoh: the router does discovery).
    #[arg(long)]
    pub multicast_scouting: bool,
}

impl NetworkArgs {
    /// The session options; an error when there is nowhere to connect or listen.
    pub fn session_options(&self) -> anyhow::Result<SessionOptions> {
        if self.connect.is_empty() && self.listen.is_empty() && self.zenoh_config.is_none() {
            anyhow::bail!(
                "give --connect tcp/HOST:7447 (a router or peer), --listen tcp/HOST:PORT or --zenoh-config FILE"
            );
        }
        Ok(SessionOptions {
            config_file: self.zenoh_config.clone(),
            connect: self.connect.clone(),
            listen: self.listen.clone(),
            multicast_scouting: self.multicast_scouting,
        })
    }

    /// The ROS domain: --domain, else ROS_DOMAIN_ID, else 0.
    pub fn domain(&self) -> anyhow::Result<u32> {
        if let Some(d) = self.domain {
            return Ok(d);
        }
        match std::env::var("ROS_DOMAIN_ID") {
            Ok(v) if !v.trim().is_empty() => v
                .trim()
                .parse()
                .with_context(|| format!("ROS_DOMAIN_ID is `{v}`; expected a number such as 0")),
            _ => Ok(0),
        }
    }
}

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub sensor: SensorArgs,
    /// The topic to track on: `sensor_msgs/msg/PointCloud2`, or with --camera-info a depth
    /// `sensor_msgs/msg/Image` (16UC1 or mono16 in millimetres, 32FC1 in metres).
    #[arg(long, value_name = "TOPIC")]
    pub input: String,
    /// The depth image's `sensor_msgs/msg/CameraInfo` topic (`/camera/depth/camera_info`): --input
    /// is then a depth image, paired with the camera info of the same stamp.
    #[arg(long, value_name = "TOPIC")]
    pub camera_info: Option<String>,
    #[command(flatten)]
    pub network: NetworkArgs,
    /// The floor frame's name in the published headers.
    #[arg(long, value_name = "NAME", default_value = "floor")]
    pub frame_id: String,
    /// Process every frame, in order, with a bounded queue that holds the sender back when full
    /// (default: latest only, a frame arriving while another waits replaces it and is counted).
    #[arg(long)]
    pub lossless: bool,
    /// With --lossless: frames the queue holds.
    #[arg(long, value_name = "N", default_value_t = 8, requires = "lossless")]
    pub queue: usize,
    /// Also write the processed frames' tracks.csv here, as `startrack track` does.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// The ROS node's name.
    #[arg(long, value_name = "NAME", default_value = "startrack")]
    pub node_name: String,
}

/// A received message, in Zenoh's buffers (not copied).
enum Message {
    Cloud(ZBytes),
    Depth { image: ZBytes, camera_info: ZBytes },
}

/// A frame as the receiving thread hands it over.
struct Incoming {
    message: Message,
    received: Instant,
}

/// Depth images waiting for the CameraInfo of their stamp (and the other way round): a few
/// frames' worth, as a camera sends the two on separate topics.
const PAIRING_CAPACITY: usize = 8;

/// What the processing thread measures.
#[derive(Default)]
struct Stats {
    processed: u64,
    rejected: u64,
    /// Receive → publish, ms, since the previous status.
    window_ms: Vec<f64>,
    /// The whole run's, ms.
    latency_ms: Vec<f64>,
    decode_ms: Vec<f64>,
    publish_ms: Vec<f64>,
    pipeline_ms: Vec<f64>,
    last_stamp_s: Option<f64>,
    tracks: usize,
}

fn median(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

fn max(values: &[f64]) -> Option<f64> {
    values.iter().copied().reduce(f64::max)
}

/// The value behind `m`, also when a thread panicked holding it (the counts stay usable).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let config = args.sensor.load()?;
    let robot = match &config.target.urdf {
        Some(urdf) => RobotModel::from_urdf_file(urdf)?,
        None => RobotModel::turtlebot4(),
    };
    let input = Topic::new(&args.input).context("--input")?;
    let options = args.network.session_options()?;
    let domain = args.network.domain()?;
    let mut server =
        Server::new(&config, &robot, &args.frame_id).context("setting up the tracker")?;
    let mut tracks_csv = match &args.out {
        Some(dir) => {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            let path = dir.join("tracks.csv");
            Some(
                TracksWriter::create(&path, config.tracker.test_angle_count())
                    .with_context(|| format!("creating {}", path.display()))?,
            )
        }
        None => None,
    };

    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // The first signal stops serve cleanly; a second one, while it stops, ends it at once.
        signal_hook::flag::register_conditional_shutdown(signal, 1, Arc::clone(&stop))
            .and_then(|_| signal_hook::flag::register(signal, Arc::clone(&stop)))
            .context("installing the SIGINT/SIGTERM handler")?;
    }

    let session = open_session(&options)?;
    let mut node = RosNode::new(session, domain, &args.node_name, "")?;
    let track_topic = Topic::new(topics::TRACK)?;
    let contour_topic = Topic::new(topics::CONTOUR)?;
    let status_topic = Topic::new(topics::STATUS)?;
    let mut track_pub = node.publisher(&track_topic, &types::ODOMETRY, args.lossless)?;
    let mut contour_pub = node.publisher(&contour_topic, &types::POLYGON_STAMPED, args.lossless)?;
    let mut status_pub = node.publisher(&status_topic, &types::STRING, false)?;

    let policy = if args.lossless {
        QueuePolicy::Lossless {
            capacity: args.queue,
        }
    } else {
        QueuePolicy::LatestOnly
    };
    let queue = Arc::new(FrameQueue::new(policy));
    let pairer: Arc<Mutex<StampPairer<(ZBytes, Instant), ZBytes>>> =
        Arc::new(Mutex::new(StampPairer::new(PAIRING_CAPACITY)));
    let mut subscriptions = Vec::new();
    match &args.camera_info {
        None => {
            let queue = Arc::clone(&queue);
            subscriptions.push(node.subscribe(&input, &types::POINTCLOUD2, move |r| {
                queue.push(Incoming {
                    message: Message::Cloud(r.payload),
                    received: Instant::now(),
                });
            })?);
        }
        Some(info_topic) => {
            let info_topic = Topic::new(info_topic).context("--camera-info")?;
            // A message whose header cannot be read goes on as its own frame, to be rejected
            // (and counted) by the decoder.
            let push = {
                let queue = Arc::clone(&queue);
                move |(image, received): (ZBytes, Instant), camera_info: ZBytes| {
                    queue.push(Incoming {
                        message: Message::Depth { image, camera_info },
                        received,
                    });
                }
            };
            let (images, push_image) = (Arc::clone(&pairer), push.clone());
            subscriptions.push(node.subscribe(&input, &types::IMAGE, move |r| {
                let received = Instant::now();
                let Some(stamp) = header_stamp_ns(&r.payload) else {
                    push_image((r.payload, received), ZBytes::new());
                    return;
                };
                let pair = lock(&images).image(stamp, (r.payload, received));
                if let Some((image, info)) = pair {
                    push_image(image, info);
                }
            })?);
            let infos = Arc::clone(&pairer);
            subscriptions.push(node.subscribe(&info_topic, &types::CAMERA_INFO, move |r| {
                let Some(stamp) = header_stamp_ns(&r.payload) else {
                    eprintln!(
                        "startrack: warning: a CameraInfo without a readable header, ignored"
                    );
                    return;
                };
                let pair = lock(&infos).camera_info(stamp, r.payload);
                if let Some((image, info)) = pair {
                    push(image, info);
                }
            })?);
        }
    }
    eprintln!(
        "startrack: serving {}{} on domain {domain} as node {} (session {}), {}",
        input,
        args.camera_info
            .as_ref()
            .map_or(String::new(), |t| format!(" with camera info {t}")),
        args.node_name,
        node.node().session_id,
        if args.lossless {
            format!("lossless, queue of {}", args.queue)
        } else {
            "latest frame only".to_string()
        }
    );

    let stats = Arc::new(Mutex::new(Stats::default()));
    let started = Instant::now();
    // Status once a second; it also watches for the signal and closes the queue.
    let status_thread = {
        let (queue, stats, stop) = (Arc::clone(&queue), Arc::clone(&stats), Arc::clone(&stop));
        let pairer = Arc::clone(&pairer);
        std::thread::spawn(move || -> anyhow::Result<()> {
            let mut next = Instant::now() + Duration::from_secs(1);
            while !stop.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(50));
                if Instant::now() < next {
                    continue;
                }
                next += Duration::from_secs(1);
                let counts = queue.counts();
                let status = {
                    let mut s = lock(&stats);
                    let window = std::mem::take(&mut s.window_ms);
                    Status {
                        uptime_s: started.elapsed().as_secs_f64(),
                        frames_in: counts.pushed,
                        frames_processed: s.processed,
                        frames_dropped: counts.dropped,
                        frames_rejected: s.rejected,
                        queued: counts.queued,
                        images_unpaired: lock(&pairer).unpaired_images(),
                        latency_ms_median: median(&window),
                        latency_ms_max: max(&window),
                        last_stamp_s: s.last_stamp_s,
                        tracks: s.tracks,
                    }
                };
                status_pub.put(&encode_status(&status))?;
            }
            queue.close();
            Ok(())
        })
    };

    let processing = (|| -> anyhow::Result<()> {
        // Where a message that came in fragments is gathered, reused from frame to frame.
        let (mut gathered, mut gathered_info) = (Vec::new(), Vec::new());
        while let Some(frame) = queue.pop() {
            let t0 = Instant::now();
            let decoded = match &frame.message {
                Message::Cloud(payload) => server.decode(contiguous(payload, &mut gathered)),
                Message::Depth { image, camera_info } => server.decode_depth(
                    contiguous(image, &mut gathered),
                    contiguous(camera_info, &mut gathered_info),
                ),
            }
            .map(|_| ());
            let t1 = Instant::now();
            let output = match decoded.and_then(|()| server.step()) {
                Ok(o) => o,
                Err(e) => {
                    eprintln!("startrack: warning: skipped: {e:#}");
                    lock(&stats).rejected += 1;
                    continue;
                }
            };
            let t2 = Instant::now();
            let messages = server.encode(&output);
            for (odom, contour) in &messages {
                track_pub.put(odom)?;
                contour_pub.put(contour)?;
            }
            let t3 = Instant::now();
            if let Some(w) = &mut tracks_csv {
                for row in output.track_rows() {
                    w.write(row).context("writing tracks.csv")?;
                }
            }
            let mut s = lock(&stats);
            s.processed += 1;
            let latency = ms(t3 - frame.received);
            s.window_ms.push(latency);
            s.latency_ms.push(latency);
            s.decode_ms.push(ms(t1 - t0));
            s.pipeline_ms.push(ms(t2 - t1));
            s.publish_ms.push(ms(t3 - t2));
            s.last_stamp_s = Some(output.stamp_s);
            s.tracks = messages.len();
        }
        Ok(())
    })();
    // Whatever ended the loop, stop the status thread and the subscription before the summary.
    stop.store(true, Ordering::Relaxed);
    queue.close();
    let status_result = status_thread
        .join()
        .map_err(|_| anyhow::anyhow!("the status thread panicked"))?;
    drop(subscriptions);
    if let Some(w) = &mut tracks_csv {
        w.flush().context("writing tracks.csv")?;
    }
    processing?;
    status_result?;

    let counts = queue.counts();
    let s = lock(&stats);
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
    eprintln!(
        "startrack: stopped after {:.1} s: {} frames in, {} processed, {} dropped, {} rejected{}; \
         latency receive -> publish {} ms median, {} ms max; per frame (median): decode {} ms, \
         detect + track {} ms, encode + publish {} ms",
        started.elapsed().as_secs_f64(),
        counts.pushed,
        s.processed,
        counts.dropped,
        s.rejected,
        match lock(&pairer).unpaired_images() {
            0 => String::new(),
            n => format!(", {n} depth images without their camera info"),
        },
        fmt(median(&s.latency_ms)),
        fmt(max(&s.latency_ms)),
        fmt(median(&s.decode_ms)),
        fmt(median(&s.pipeline_ms)),
        fmt(median(&s.publish_ms)),
    );
    drop(s);
    node.close()?;
    Ok(())
}
