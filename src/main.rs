//! The `startrack` command-line tool: a thin layer of argument parsing over the library.

mod cli;

use clap::{Parser, Subcommand};

/// Find and track a mobile robot in 3D point clouds from a LiDAR or a depth camera.
#[derive(Parser)]
#[command(name = "startrack", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The paper's experiment end to end on the built-in simulated scene; prints the comparison table.
    Demo(cli::demo::Args),
    /// Simulate, track and evaluate on N random scenes with both sensors; prints one table.
    BenchScenes(cli::bench_scenes::Args),
    /// Simulate a sensor observing the robot drive a trajectory; writes frames and ground truth.
    Simulate(cli::simulate::Args),
    /// Detect the robot in every frame of a recording -> DIR/detections.csv.
    Detect(cli::detect::Args),
    /// Detect and track the robot -> detections.csv, tracks.csv, summary.json.
    Track(cli::track::Args),
    /// One sensor's floor frame in another's from their tracks of the same run -> a fusion file block.
    Calibrate(cli::calibrate::Args),
    /// Run the GP-EOT tracker alone on 2D contour points (frame,stamp_s,x_m,y_m).
    Filter(cli::filter::Args),
    /// Evaluate tracks and detections against ground truth.
    Eval(cli::eval::Args),
    /// Print a sensor preset as TOML, to copy and edit.
    Config(cli::config::Args),
    /// Show what a recording holds (frames, topics, fields).
    Info(cli::info::Args),
    /// Live: track a PointCloud2 topic on Zenoh (ROS 2 rmw_zenoh) and publish the tracks.
    #[cfg(feature = "zenoh")]
    Serve(cli::serve::Args),
    /// Live: publish a recording's frames as PointCloud2 on Zenoh with the recorded timing.
    #[cfg(feature = "zenoh")]
    Replay(cli::replay::Args),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo(a) => cli::demo::run(a),
        Command::BenchScenes(a) => cli::bench_scenes::run(a),
        Command::Simulate(a) => cli::simulate::run(a),
        Command::Detect(a) => cli::detect::run(a),
        Command::Track(a) => cli::track::run(a),
        Command::Calibrate(a) => cli::calibrate::run(a),
        Command::Filter(a) => cli::filter::run(a),
        Command::Eval(a) => cli::eval::run(a),
        Command::Config(a) => cli::config::run(a),
        Command::Info(a) => cli::info::run(a),
        #[cfg(feature = "zenoh")]
        Command::Serve(a) => cli::serve::run(a),
        #[cfg(feature = "zenoh")]
        Command::Replay(a) => cli::replay::run(a),
    };
    if let Err(e) = result {
        eprintln!("startrack: error: {}", error_chain(&e));
        std::process::exit(1);
    }
}

/// The error and its causes on one line, `a: b: c`, leaving out a cause whose text the message before
/// it already ends with (library errors show their I/O cause themselves). A cause of several lines (a
/// summary and a list of candidates) puts its summary in the chain and its list after it, so the
/// first line stays the whole story and the list is never glued to a later cause.
fn error_chain(e: &anyhow::Error) -> String {
    let mut line = String::new();
    let mut seen = String::new();
    let mut details = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if seen.ends_with(&text) {
            continue;
        }
        seen.push_str(&text);
        let (first, rest) = text.split_once('\n').unwrap_or((&text, ""));
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(first);
        if !rest.is_empty() {
            details.push('\n');
            details.push_str(rest);
        }
    }
    line + &details
}
