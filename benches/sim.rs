//! Simulator hot paths, single-threaded: one D435i 848×480 frame and one Cube 1 frame of the default
//! scene with the robot in view (the static scene is cast once, outside the timing).
//!
//! `Simulator::frame` runs on the calling thread only (rayon is used for the static cast). Each frame
//! is timed twice: wall clock (criterion's default) and the thread's CPU time from
//! `/proc/thread-self/schedstat` (`*_cpu`), which a machine shared with other jobs inflates less.

use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use startrack::Sensor;
use startrack::sim::{Scenario, Simulator, Trajectory};

/// This thread's CPU time so far, when the kernel exposes it.
fn thread_cpu() -> Option<Duration> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = text.split_whitespace().next()?.parse().ok()?;
    Some(Duration::from_nanos(ns))
}

fn bench(c: &mut Criterion) {
    for (name, sensor, frame) in [
        ("d435i_848x480_frame", Sensor::D435i, 150),
        ("cube1_frame", Sensor::Cube1, 20),
    ] {
        let sim = Simulator::new(&Scenario::preset(sensor, Trajectory::straight()))
            .expect("the preset scenario is valid");
        c.bench_function(name, |b| b.iter(|| std::hint::black_box(sim.frame(frame))));
        if thread_cpu().is_some() {
            c.bench_function(&format!("{name}_cpu"), |b| {
                b.iter_custom(|iters| {
                    let wall = Instant::now();
                    let start = thread_cpu().unwrap_or_default();
                    for _ in 0..iters {
                        std::hint::black_box(sim.frame(frame));
                    }
                    // Fall back to the wall clock if the counter vanished mid-run.
                    thread_cpu()
                        .map(|end| end.saturating_sub(start))
                        .unwrap_or_else(|| wall.elapsed())
                })
            });
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
