//! `startrack replay RECORDING --rate 1.0 (--connect EP | --listen EP)`: publishes any recording
//! startrack reads as live `sensor_msgs/msg/PointCloud2` on rmw_zenoh's keys, with the recorded
//! timing scaled by `--rate` (`--rate 0`: as fast as the subscriber takes them), so that `serve`
//! can be tried without a sensor (docs/live.md). With `--camera-info TOPIC` it publishes a
//! recording's depth stream instead, its `sensor_msgs/msg/Image` and `sensor_msgs/msg/CameraInfo`
//! messages as they are recorded.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Context;
use startrack::io::{DepthMessage, DepthMessageKind, OpenOptions};
use startrack::live::messages::encode_cloud;
use startrack::live::transport::{RosNode, RosPublisher, open_session};
use startrack::live::{Topic, types};

use super::serve::NetworkArgs;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A recording or a folder of frames, as `startrack track` reads them.
    pub recording: PathBuf,
    /// The point-cloud topic to read from a bag (default: the only one).
    #[arg(long, value_name = "NAME")]
    pub topic: Option<String>,
    /// The frame rate of a folder of frames without timestamps.
    #[arg(long, value_name = "HZ", default_value_t = 10.0)]
    pub frames_hz: f64,
    /// The topic to publish on (the depth images' with --camera-info).
    #[arg(long, value_name = "TOPIC", default_value = "/points")]
    pub output: String,
    /// Publish the recording's depth images as they are (`sensor_msgs/msg/Image` on --output)
    /// and their `sensor_msgs/msg/CameraInfo` on this topic, instead of point clouds: for
    /// `serve --camera-info`. The recording must be a rosbag2 (CDR) with a depth image topic.
    #[arg(long, value_name = "TOPIC")]
    pub camera_info: Option<String>,
    /// The sensor frame's name in the published headers.
    #[arg(long, value_name = "NAME", default_value = "sensor")]
    pub frame_id: String,
    /// Playback speed: 1 is the recorded timing, 4 four times faster, 0 as fast as the subscriber
    /// takes the frames.
    #[arg(long, value_name = "R", default_value_t = 1.0)]
    pub rate: f64,
    /// Never drop a frame: a congested link holds replay back, and replay fails when no subscriber
    /// appears within --wait-s.
    #[arg(long)]
    pub lossless: bool,
    /// How long to wait for a subscriber before the first frame.
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    pub wait_s: f64,
    #[command(flatten)]
    pub network: NetworkArgs,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.rate.is_finite() && args.rate >= 0.0) {
        anyhow::bail!(
            "--rate {}: expected 0 (as fast as possible) or a positive speed",
            args.rate
        );
    }
    if !(args.wait_s.is_finite() && args.wait_s >= 0.0) {
        anyhow::bail!("--wait-s {}: expected seconds, 0 or more", args.wait_s);
    }
    let topic = Topic::new(&args.output).context("--output")?;
    let options = args.network.session_options()?;
    let domain = args.network.domain()?;
    if let Some(info_topic) = &args.camera_info {
        return replay_depth(&args, &topic, info_topic);
    }
    let open = OpenOptions {
        rate_hz: args.frames_hz,
        topic: args.topic.clone(),
    };
    let frames = startrack::io::open(&args.recording, &open)
        .with_context(|| format!("opening {}", args.recording.display()))?;

    let session = open_session(&options)?;
    let mut node = RosNode::new(session, domain, "startrack_replay", "")?;
    let mut publisher = node.publisher(&topic, &types::POINTCLOUD2, blocking(&args))?;
    wait_for_subscribers(&args, &[&publisher], domain)?;

    let started = Instant::now();
    let mut first_stamp_s: Option<f64> = None;
    let mut published = 0usize;
    for (index, frame) in frames.enumerate() {
        let frame = frame.with_context(|| format!("reading frame {index}"))?;
        let first = *first_stamp_s.get_or_insert(frame.stamp_s);
        pace(&args, frame.stamp_s - first, started);
        publisher.put(&encode_cloud(frame.stamp_s, &args.frame_id, &frame.cloud))?;
        published += 1;
    }
    finish(node, published, &topic, started)
}

/// Whether puts wait for a congested link rather than drop (lossless, or as fast as possible).
fn blocking(args: &Args) -> bool {
    args.lossless || args.rate == 0.0
}

/// Waits up to --wait-s for a subscriber on each publisher's key: an error with --lossless, else
/// a warning.
fn wait_for_subscribers(
    args: &Args,
    publishers: &[&RosPublisher],
    domain: u32,
) -> anyhow::Result<()> {
    let waited = Instant::now();
    for publisher in publishers {
        while !publisher.has_subscribers()? {
            if waited.elapsed().as_secs_f64() >= args.wait_s {
                if args.lossless {
                    anyhow::bail!(
                        "no subscriber on {} after {} s (--lossless waits for one; is serve running on domain {domain}?)",
                        publisher.key(),
                        args.wait_s
                    );
                }
                eprintln!(
                    "startrack: warning: no subscriber on {} yet; publishing anyway",
                    publisher.key()
                );
                return Ok(());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    Ok(())
}

/// Sleeps until a message `since_first_s` after the first is due at --rate (none at rate 0).
fn pace(args: &Args, since_first_s: f64, started: Instant) {
    if args.rate > 0.0 {
        let due = Duration::from_secs_f64((since_first_s / args.rate).max(0.0));
        if let Some(wait) = due.checked_sub(started.elapsed()) {
            std::thread::sleep(wait);
        }
    }
}

fn finish(node: RosNode, published: usize, topic: &Topic, started: Instant) -> anyhow::Result<()> {
    // Samples still in Zenoh's transmission queue go out before the session closes.
    std::thread::sleep(Duration::from_millis(300));
    eprintln!(
        "startrack: published {published} frames on {} in {:.2} s",
        topic,
        started.elapsed().as_secs_f64()
    );
    node.close()?;
    Ok(())
}

/// `--camera-info`: the recording's depth images and camera infos, as recorded, at the images'
/// header stamps.
fn replay_depth(args: &Args, topic: &Topic, info_topic: &str) -> anyhow::Result<()> {
    let info_topic = Topic::new(info_topic).context("--camera-info")?;
    let domain = args.network.domain()?;
    let mut messages =
        startrack::io::open_depth_messages(&args.recording, args.topic.as_deref())
            .with_context(|| format!("opening the depth stream of {}", args.recording.display()))?;
    eprintln!(
        "startrack: replaying {} and {} of {}",
        messages.image_topic(),
        messages.camera_info_topic(),
        args.recording.display()
    );
    let session = open_session(&args.network.session_options()?)?;
    let mut node = RosNode::new(session, domain, "startrack_replay", "")?;
    let mut images = node.publisher(topic, &types::IMAGE, blocking(args))?;
    let mut infos = node.publisher(&info_topic, &types::CAMERA_INFO, blocking(args))?;
    wait_for_subscribers(args, &[&images, &infos], domain)?;

    let started = Instant::now();
    let mut first_ns: Option<i64> = None;
    let mut published = 0usize;
    while let Some(DepthMessage {
        kind,
        stamp_ns,
        cdr,
    }) = messages.next_message()?
    {
        let first = *first_ns.get_or_insert(stamp_ns);
        pace(args, (stamp_ns - first) as f64 / 1e9, started);
        match kind {
            DepthMessageKind::CameraInfo => infos.put(cdr)?,
            DepthMessageKind::Image => {
                images.put(cdr)?;
                published += 1;
            }
        }
    }
    finish(node, published, topic, started)
}
