//! Detector benches (paper Algorithm 1) on seeded synthetic frames, single-threaded.
//!
//! - `detect/d435i_848x480`: the whole per-frame detection on a ray-cast 848×480 D435i-like frame
//!   (fx = fy = 425, cx = 422, cy = 239, 0.5 m up, level; floor, a wall at 3.5 m beyond the area, the
//!   robot as a cylinder r 0.17 h 0.35 at 1.5 m, one robot-sized box inside the area, 1 cm depth noise).
//!   Target ≤ 5 ms (stretch 2 ms). Stages are timed separately below it.
//! - `dbscan/cropped_frame`: DBSCAN (eps 0.03, 30) on that frame's cropped points, floor included
//!   (~139k), and `dbscan/cropped_frame_wall_inside` on the same frame with the wall at 2.45 m, inside
//!   the area (~200k+). Target ≤ 40 ms for ~200k (stretch 20 ms).
//! - `detect/cube_20k`: the whole detection on a ~20k-point Cube-like frame. Target ≤ 0.3 ms.
//!
//! Each DBSCAN and detection figure also runs with `cluster.eps = "range"` (`cpu/…_range`: eps by
//! range, `startrack::internals::detect::range_eps`).
//!
//! Run: `cargo bench --bench detect`. The point counts of each stage are printed once.

#[path = "../tests/support/detect_scene.rs"]
mod scene;

use criterion::{Criterion, criterion_group, criterion_main};
use scene::{bench_camera_frame, bench_cube_frame};
use startrack::Detector;
use startrack::internals::detect::Dbscan;
use startrack::internals::detect::crop::Area;
use startrack::internals::detect::ground::is_ground;
use startrack::internals::detect::range_eps::range_eps;
use startrack::{Config, PointCloud, Sensor};

fn report(name: &str, detector: &mut Detector, cloud: &PointCloud) {
    let r = detector.detect(cloud);
    let robot_points = cloud
        .labels
        .as_ref()
        .map_or(0, |l| l.iter().filter(|v| **v == 1).count());
    eprintln!(
        "{name}: {} points ({robot_points} robot), after crop {}, after ground {}, clusters {}, \
         detected {:?}",
        r.stats.input_points,
        r.stats.after_crop,
        r.stats.after_ground,
        r.stats.clusters,
        r.detection.as_ref().map(|d| (
            d.robot.points,
            (d.robot.cost * 1000.0).round() / 1000.0,
            [d.robot.center_floor.x, d.robot.center_floor.y].map(|v| (v * 1000.0).round() / 1000.0)
        ))
    );
    for c in &r.candidates {
        eprintln!(
            "  candidate: {} points, cost {:.3}, edges {:.3?}",
            c.points,
            c.cost,
            c.edges_m()
        );
    }
}

trait Edges {
    fn edges_m(&self) -> [f64; 3];
}
impl Edges for startrack::Candidate {
    fn edges_m(&self) -> [f64; 3] {
        self.obb.edges_m
    }
}

/// This thread's on-CPU time in ns (/proc/thread-self/schedstat, field 1), or `None` off Linux.
fn cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Median on-CPU and wall time per call over `rounds` rounds of `per_round` calls: the machine is
/// shared, so wall time (what criterion reports) includes time spent waiting for a core.
fn cpu_median(name: &str, rounds: usize, per_round: usize, mut f: impl FnMut()) {
    let mut cpu = Vec::new();
    let mut wall = Vec::new();
    for _ in 0..rounds {
        let (c0, w0) = (cpu_ns(), std::time::Instant::now());
        for _ in 0..per_round {
            f();
        }
        let w = w0.elapsed().as_secs_f64() * 1e3 / per_round as f64;
        if let (Some(a), Some(b)) = (c0, cpu_ns()) {
            cpu.push((b - a) as f64 / 1e6 / per_round as f64);
        }
        wall.push(w);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    eprintln!(
        "{name}: median on-CPU {:.3} ms, wall {:.3} ms per call",
        median(&mut cpu),
        median(&mut wall)
    );
}

fn benches(c: &mut Criterion) {
    let config = Config::preset(Sensor::D435i);
    let cloud = bench_camera_frame(3.5, 1);
    let mut detector = Detector::new(&config, &cloud).expect("the synthetic floor fits");
    report("d435i 848x480", &mut detector, &cloud);
    cpu_median("cpu/detect/d435i_848x480", 15, 10, || {
        std::hint::black_box(detector.detect(&cloud));
    });
    c.bench_function("detect/d435i_848x480", |b| {
        b.iter(|| detector.detect(std::hint::black_box(&cloud)))
    });
    // The same frame without the views of the robot (`target.views`) and their free-space test:
    // what they cost per frame.
    let mut no_views = config.clone();
    no_views.target.views = false;
    let mut plain = Detector::new(&no_views, &cloud).expect("the synthetic floor fits");
    cpu_median("cpu/detect/d435i_848x480_without_views", 15, 10, || {
        std::hint::black_box(plain.detect(&cloud));
    });

    // Stages of the same frame.
    let area = Area::from_config(&config.area);
    let plane = *detector.plane();
    let mut cropped: Vec<[f32; 3]> = Vec::new();
    let mut kept: Vec<[f32; 3]> = Vec::new();
    c.bench_function("stage/crop_and_ground_848x480", |b| {
        b.iter(|| {
            kept.clear();
            for p in &cloud.points {
                if area.contains(p) && !is_ground(&plane, config.ground.remove_m, p) {
                    kept.push(*p);
                }
            }
            kept.len()
        })
    });
    cropped.extend(cloud.points.iter().filter(|p| area.contains(p)));
    kept.clear();
    kept.extend(
        cropped
            .iter()
            .filter(|p| !is_ground(&plane, config.ground.remove_m, p)),
    );
    let mut dbscan = Dbscan::new(config.cluster.eps_m, config.cluster.min_points).expect("valid");
    let mut range_config = config.clone();
    range_config.cluster.eps = startrack::EpsMode::Range;
    let table = range_eps(&range_config)
        .expect("a valid eps table")
        .expect("range mode");
    let mut by_range =
        Dbscan::with_range_eps(table, config.cluster.min_points).expect("valid parameters");
    let mut range_detector =
        Detector::new(&range_config, &cloud).expect("the synthetic floor fits");
    cpu_median("cpu/detect/d435i_848x480_range", 15, 10, || {
        std::hint::black_box(range_detector.detect(&cloud));
    });
    eprintln!(
        "dbscan inputs: {} kept points, {} cropped points (floor included)",
        kept.len(),
        cropped.len()
    );
    c.bench_function("stage/dbscan_kept_848x480", |b| {
        b.iter(|| {
            dbscan
                .cluster(std::hint::black_box(&kept))
                .expect("in range")
        })
    });
    cpu_median("cpu/stage/dbscan_kept_848x480", 15, 10, || {
        std::hint::black_box(dbscan.cluster(&kept).expect("in range"));
    });
    cpu_median("cpu/stage/dbscan_kept_848x480_range", 15, 10, || {
        std::hint::black_box(by_range.cluster(&kept).expect("in range"));
    });
    cpu_median("cpu/dbscan/cropped_frame", 7, 3, || {
        std::hint::black_box(dbscan.cluster(&cropped).expect("in range"));
    });
    cpu_median("cpu/dbscan/cropped_frame_range", 7, 3, || {
        std::hint::black_box(by_range.cluster(&cropped).expect("in range"));
    });
    c.bench_function("dbscan/cropped_frame", |b| {
        b.iter(|| {
            dbscan
                .cluster(std::hint::black_box(&cropped))
                .expect("in range")
        })
    });
    // ~200k points: the same frame with the wall moved into the area (2.45 m), cropped, floor kept.
    let walled = bench_camera_frame(2.45, 2);
    let cropped_200k: Vec<[f32; 3]> = walled
        .points
        .iter()
        .filter(|p| area.contains(p))
        .copied()
        .collect();
    let k = dbscan.cluster(&cropped_200k).expect("in range");
    eprintln!(
        "dbscan/cropped_frame_wall_inside: {} points, {k} clusters",
        cropped_200k.len()
    );
    cpu_median("cpu/dbscan/cropped_frame_wall_inside", 7, 3, || {
        std::hint::black_box(dbscan.cluster(&cropped_200k).expect("in range"));
    });
    cpu_median("cpu/dbscan/cropped_frame_wall_inside_range", 7, 3, || {
        std::hint::black_box(by_range.cluster(&cropped_200k).expect("in range"));
    });
    c.bench_function("dbscan/cropped_frame_wall_inside", |b| {
        b.iter(|| {
            dbscan
                .cluster(std::hint::black_box(&cropped_200k))
                .expect("in range")
        })
    });

    let cube_config = Config::preset(Sensor::Cube1);
    let cube = bench_cube_frame();
    let mut cube_detector = Detector::new(&cube_config, &cube).expect("the synthetic floor fits");
    report("cube", &mut cube_detector, &cube);
    cpu_median("cpu/detect/cube_20k", 15, 50, || {
        std::hint::black_box(cube_detector.detect(&cube));
    });
    let mut cube_range_config = cube_config.clone();
    cube_range_config.cluster.eps = startrack::EpsMode::Range;
    let mut cube_range =
        Detector::new(&cube_range_config, &cube).expect("the synthetic floor fits");
    cpu_median("cpu/detect/cube_20k_range", 15, 50, || {
        std::hint::black_box(cube_range.detect(&cube));
    });
    c.bench_function("detect/cube_20k", |b| {
        b.iter(|| cube_detector.detect(std::hint::black_box(&cube)))
    });
}

criterion_group! {
    name = detect;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(4));
    targets = benches
}
criterion_main!(detect);
