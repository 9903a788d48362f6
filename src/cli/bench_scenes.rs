//! `startrack bench-scenes [--scenes N] [--seed S] [--sensor X] [--out DIR]`: the random-scene bank.
//!
//! Runs simulate + detect + track + eval in memory on the random scenes of seeds S … S+N−1
//! (`sim::random_scene`), for each sensor (or the one given), each with the configuration drawn for
//! its room and mount, and prints one table: per run the detection rate, false detections, position
//! and heading RMSE, IoU, NEES, how long after the robot became visible a track was confirmed, and
//! the per-run bars it fails; then per sensor the aggregate (pooled detection rate, median and worst
//! RMSE, how many runs fail). Writes `DIR/<sensor>_<seed>/{scenario.toml, config.toml, eval.json}`
//! (each run reruns with `startrack simulate --scenario` and `startrack track --config`),
//! `DIR/report.md` and `DIR/summary.json`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::Context;
use rayon::prelude::*;
use serde::Serialize;
use startrack::Sensor;
use startrack::experiment::{BankAggregate, SceneRun, bank_bars, run_random_scene_with};

use super::common::parse_sensor;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Number of random scenes.
    #[arg(long, default_value_t = 20)]
    pub scenes: u64,
    /// Seed of the first scene; scene k has seed S + k.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// One sensor only (default: both).
    #[arg(long, value_parser = parse_sensor)]
    pub sensor: Option<Sensor>,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "out/bench-scenes")]
    pub out: PathBuf,
    /// Robots per scene: 1, or 2–3 on crossing paths (docs/simulator.md, "Several robots"), which
    /// fills the ID switches column.
    #[arg(long, default_value_t = 1)]
    pub robots: usize,
    /// A person walks past robot 0 in every scene (docs/simulator.md, "A walking person"); the
    /// table then counts the frames with the person in the room and those in which the detection
    /// or a track is on the person (a per-run bar: none).
    #[arg(long)]
    pub person: bool,
}

#[derive(Serialize)]
struct Summary<'a> {
    scenes: u64,
    first_seed: u64,
    bars: Bars,
    aggregate: Vec<BankAggregate>,
    runs: &'a [SceneRun],
}

#[derive(Serialize)]
struct Bars {
    confirm_s: f64,
    run_rmse_m: f64,
    false_fraction: f64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.scenes > 0, "--scenes must be at least 1");
    let last = args
        .seed
        .checked_add(args.scenes - 1)
        .context("--seed + --scenes overflows")?;
    let sensors: Vec<Sensor> = args.sensor.map_or(Sensor::ALL.to_vec(), |s| vec![s]);
    let out = &args.out;
    anyhow::ensure!(
        (1..=3).contains(&args.robots),
        "--robots must be 1, 2 or 3, got {}",
        args.robots
    );
    let (runs, aggregate) = run_bank(args.seed, last, &sensors, args.robots, args.person, out)?;
    let table = table(&runs, &aggregate);
    outln!("{table}");
    let report = out.join("report.md");
    std::fs::write(&report, report_md(&args, &table))
        .with_context(|| format!("writing {}", report.display()))?;
    let summary = Summary {
        scenes: args.scenes,
        first_seed: args.seed,
        bars: Bars {
            confirm_s: bank_bars::CONFIRM_S,
            run_rmse_m: bank_bars::RUN_RMSE_M,
            false_fraction: bank_bars::FALSE_FRACTION,
        },
        aggregate,
        runs: &runs,
    };
    let path = out.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Runs the bank's scenes `first..=last` for `sensors` (with `robots` robots, and a walking person
/// when `person`), writing each run's folder under `out`, with
/// a progress bar on a terminal; gives the runs (Cube 1 first, by seed) and each sensor's aggregate.
pub(crate) fn run_bank(
    first: u64,
    last: u64,
    sensors: &[Sensor],
    robots: usize,
    person: bool,
    out: &Path,
) -> anyhow::Result<(Vec<SceneRun>, Vec<BankAggregate>)> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    // The camera's runs are the long ones: first, so that both cores stay busy to the end.
    let jobs: Vec<(Sensor, u64)> = sensors
        .iter()
        .rev()
        .flat_map(|&s| (first..=last).map(move |seed| (s, seed)))
        .collect();
    let bar = if std::io::stderr().is_terminal() {
        let b = indicatif::ProgressBar::new(jobs.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("random scenes {bar:40} {pos}/{len} runs")
                .context("progress bar template")?,
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let results: Vec<anyhow::Result<SceneRun>> = jobs
        .par_iter()
        .map(|&(sensor, seed)| {
            let (scene, run) = run_random_scene_with(sensor, seed, robots, person, |_, _| {})
                .with_context(|| format!("random scene {seed}, {sensor}"))?;
            let dir = out.join(format!("{sensor}_{seed}"));
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            for (name, text) in [
                ("scenario.toml", scene.scenario.to_toml()),
                ("config.toml", scene.config.to_toml()),
                (
                    "eval.json",
                    serde_json::to_string_pretty(&run.metrics)? + "\n",
                ),
            ] {
                let path = dir.join(name);
                std::fs::write(&path, text)
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            bar.inc(1);
            Ok(run)
        })
        .collect();
    bar.finish_and_clear();
    let mut runs = results.into_iter().collect::<anyhow::Result<Vec<_>>>()?;
    runs.sort_by_key(|r| (r.sensor != Sensor::Cube1, r.seed));
    let aggregate = sensors
        .iter()
        .filter_map(|&s| BankAggregate::of(s, &runs))
        .collect();
    Ok((runs, aggregate))
}

fn cm(v: Option<f64>) -> String {
    v.map_or("–".into(), |e| format!("{:.2}", 100.0 * e))
}

fn fixed(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |x| format!("{x:.digits$}"))
}

fn percent(v: Option<f64>) -> String {
    v.map_or("–".into(), |x| format!("{:.1} %", 100.0 * x))
}

/// The per-run table and the aggregate lines below it (markdown).
pub(crate) fn table(runs: &[SceneRun], aggregate: &[BankAggregate]) -> String {
    // With a walking person, a column of the frames they are in and those taken for the robot.
    let person = runs.iter().any(|r| r.person_frames.is_some());
    let (person_head, person_rule) = if person {
        (" person frames (on person) |", "---|")
    } else {
        ("", "")
    };
    let mut s = format!(
        "| scene | sensor | room (m) | objects | frames | detection rate | false | position RMSE (cm) | heading RMSE (rad) | mean IoU | mean NEES | confirmed after (s) | ID switches |{person_head} fails |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|{person_rule}---|\n",
    );
    for r in runs {
        let m = &r.metrics;
        let person_cell = if person {
            format!(
                " {} ({}) |",
                r.person_frames.unwrap_or(0),
                r.on_person_frames.unwrap_or(0)
            )
        } else {
            String::new()
        };
        s += &format!(
            "| {} | {} | {:.1} × {:.1} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |{person_cell} {} |\n",
            r.seed,
            r.sensor,
            r.room_m[0],
            r.room_m[1],
            r.objects,
            m.frames,
            percent(m.detection_rate),
            m.false_detections.unwrap_or(0),
            cm(m.position_rmse_m),
            fixed(m.heading_rmse_rad, 3),
            fixed(m.mean_iou, 3),
            fixed(m.mean_nees, 2),
            fixed(r.confirmed_after_s, 2),
            m.mot
                .as_ref()
                .map_or("–".to_string(), |mot| mot.id_switches.to_string()),
            if r.fails.is_empty() {
                "–".to_string()
            } else {
                r.fails.join("; ")
            },
        );
    }
    s += "\n";
    for a in aggregate {
        s += &aggregate_line(a);
        s += "\n";
    }
    s
}

/// One line per sensor: the bank's aggregate against its bars.
pub(crate) fn aggregate_line(a: &BankAggregate) -> String {
    format!(
        "{}: {} random scenes, detection {} (bar {:.0} %), false {} of {} frames, position RMSE median {} cm (bar {:.1}), worst {} cm ({} runs without a track), heading median {} rad; {} of {} runs fail a per-run bar — {}",
        a.sensor,
        a.runs,
        percent(a.detection_rate),
        100.0 * a.detection_bar,
        a.false_detections,
        a.frames,
        cm(a.median_rmse_m),
        100.0 * a.median_rmse_bar_m,
        cm(a.worst_rmse_m),
        a.untracked_runs,
        fixed(a.median_heading_rad, 3),
        a.failing_runs,
        a.runs,
        if a.passes() { "passes" } else { "FAILS" },
    )
}

fn report_md(args: &Args, table: &str) -> String {
    format!(
        "# Random-scene bank\n\n`startrack bench-scenes --scenes {} --seed {}{}{}`: the random scenes of seeds {} to {}, \
         each sensor with the configuration drawn for its room and mount (docs/simulator.md, \"The scene bank\").\n\n\
         Per-run bars: a confirmed track within {} s of the robot showing 50 points, position RMSE ≤ {} cm, \
         false detections ≤ {} % of the frames, and with `--person` no frame with the detection or a track on the walking person. \
         ID switches are counted with `--robots 2` or `3` (– with one robot).\n\n{table}",
        args.scenes,
        args.seed,
        args.sensor
            .map_or(String::new(), |s| format!(" --sensor {s}")),
        if args.robots > 1 {
            format!(" --robots {}", args.robots)
        } else {
            String::new()
        } + if args.person { " --person" } else { "" },
        args.seed,
        args.seed + args.scenes - 1,
        bank_bars::CONFIRM_S,
        100.0 * bank_bars::RUN_RMSE_M,
        100.0 * bank_bars::FALSE_FRACTION,
    )
}
