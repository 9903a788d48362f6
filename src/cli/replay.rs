//! `startrack replay RECORDING --rate 1.0 (--connect EP | --listen EP)`: publishes any recording
//! startrack reads as live `sensor_msgs/msg/PointCloud2` on rmw_zenoh's keys, with the recorded
//! timing scaled by `--rate` (`--rate 0`: as fast as the subscriber takes them), so that `serve`
//! can be tried without a sensor (docs/live.md).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Context;
use startrack::io::OpenOptions;
use startrack::live::messages::encode_cloud;
use startrack::live::transport::{RosNode, open_session};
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
    /// The topic to publish on.
    #[arg(long, value_name = "TOPIC", default_value = "/points")]
    pub output: String,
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
    let open = OpenOptions {
        rate_hz: args.frames_hz,
        topic: args.topic.clone(),
    };
    let frames = startrack::io::open(&args.recording, &open)
        .with_context(|| format!("opening {}", args.recording.display()))?;

    let session = open_session(&options)?;
    let mut node = RosNode::new(session, domain, "startrack_replay", "")?;
    let mut publisher = node.publisher(
        &topic,
        &types::POINTCLOUD2,
        args.lossless || args.rate == 0.0,
    )?;
    let waited = Instant::now();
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
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }

    let started = Instant::now();
    let mut first_stamp_s: Option<f64> = None;
    let mut published = 0usize;
    for (index, frame) in frames.enumerate() {
        let frame = frame.with_context(|| format!("reading frame {index}"))?;
        let first = *first_stamp_s.get_or_insert(frame.stamp_s);
        if args.rate > 0.0 {
            let due = Duration::from_secs_f64(((frame.stamp_s - first) / args.rate).max(0.0));
            if let Some(wait) = due.checked_sub(started.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        publisher.put(&encode_cloud(frame.stamp_s, &args.frame_id, &frame.cloud))?;
        published += 1;
    }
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
