//! Counts the instructions of the detector's hot paths on the frames of `cargo bench --bench detect`,
//! for `valgrind --tool=callgrind` (instruction counts repeat on a noisy machine; wall time does not):
//!
//! ```sh
//! cargo build --release --example detect_instructions
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null --toggle-collect='*measured*' \
//!     target/release/examples/detect_instructions detect
//! ```
//!
//! Modes: `detect` (the whole detection of the 848×480 D435i-like frame), `kept` (DBSCAN on its
//! 15k points left after ground removal), `cropped` (DBSCAN on its cropped points, floor included),
//! `wall` (DBSCAN on the 407k-point frame with the wall inside the area), `cube` (the whole detection
//! of the 20k Cube-like frame). Each builds its frame, then runs its workload `ROUNDS` times inside
//! `measured`, so callgrind's count with `--toggle-collect='*measured*'` over `ROUNDS` is the
//! per-call count. With `EPS_MODE=range` every mode clusters with `cluster.eps = "range"` (eps by
//! range, `startrack::internals::detect::range_eps`).

#[path = "../tests/support/detect_scene.rs"]
mod scene;

use scene::{bench_camera_frame, bench_cube_frame};
use startrack::internals::detect::Dbscan;
use startrack::internals::detect::crop::Area;
use startrack::internals::detect::ground::is_ground;
use startrack::internals::detect::range_eps::range_eps;
use startrack::{Config, Detector, EpsMode, Sensor};

const ROUNDS: usize = 10;

/// Runs `work` `ROUNDS` times: the only function callgrind counts with `--toggle-collect`.
#[inline(never)]
fn measured(mut work: impl FnMut() -> usize) -> usize {
    (0..ROUNDS).map(|_| std::hint::black_box(work())).sum()
}

fn main() {
    let mode = std::env::args().nth(1).unwrap_or_else(|| "detect".into());
    let by_range = std::env::var("EPS_MODE").is_ok_and(|m| m == "range");
    let with_mode = |mut c: Config| {
        if by_range {
            c.cluster.eps = EpsMode::Range;
        }
        c
    };
    let config = with_mode(Config::preset(Sensor::D435i));
    let min_points = config.cluster.min_points;
    let new_dbscan = || match range_eps(&config).expect("a valid eps table") {
        Some(table) => Dbscan::with_range_eps(table, min_points).expect("valid"),
        None => Dbscan::new(config.cluster.eps_m, min_points).expect("valid"),
    };
    let area = Area::from_config(&config.area);
    let mut sink = 0usize;
    match mode.as_str() {
        "detect" | "kept" | "cropped" => {
            let cloud = bench_camera_frame(3.5, 1);
            let mut detector = Detector::new(&config, &cloud).expect("the synthetic floor fits");
            let plane = *detector.plane();
            let cropped: Vec<[f32; 3]> = cloud
                .points
                .iter()
                .filter(|p| area.contains(p))
                .copied()
                .collect();
            let kept: Vec<[f32; 3]> = cropped
                .iter()
                .filter(|p| !is_ground(&plane, config.ground.remove_m, p))
                .copied()
                .collect();
            let mut dbscan = new_dbscan();
            sink += match mode.as_str() {
                "detect" => measured(|| detector.detect(&cloud).candidates.len()),
                "kept" => measured(|| dbscan.cluster(&kept).expect("in range")),
                _ => measured(|| dbscan.cluster(&cropped).expect("in range")),
            };
        }
        "wall" => {
            let cloud = bench_camera_frame(2.45, 2);
            let cropped: Vec<[f32; 3]> = cloud
                .points
                .iter()
                .filter(|p| area.contains(p))
                .copied()
                .collect();
            let mut dbscan = new_dbscan();
            sink += measured(|| dbscan.cluster(&cropped).expect("in range"));
        }
        "cube" => {
            let cube_config = with_mode(Config::preset(Sensor::Cube1));
            let cloud = bench_cube_frame();
            let mut detector = Detector::new(&cube_config, &cloud).expect("the floor fits");
            sink += measured(|| detector.detect(&cloud).candidates.len());
        }
        other => panic!("unknown mode {other}: detect, kept, cropped, wall or cube"),
    }
    println!("{mode}: {sink}");
}
