//! Simulator hot paths, single-threaded: one D435i 848×480 frame and one Cube 1 frame of the default
//! scene with the robot in view (the static scene is cast once, outside the timing).

use criterion::{Criterion, criterion_group, criterion_main};
use startrack::Sensor;
use startrack::sim::{Scenario, Simulator, Trajectory};

fn bench(c: &mut Criterion) {
    // `Simulator::frame` runs on the calling thread only (rayon is used for the static cast).
    {
        for (name, sensor, frame) in [
            ("d435i_848x480_frame", Sensor::D435i, 150),
            ("cube1_frame", Sensor::Cube1, 20),
        ] {
            let sim = Simulator::new(&Scenario::preset(sensor, Trajectory::straight()))
                .expect("the preset scenario is valid");
            c.bench_function(name, |b| b.iter(|| std::hint::black_box(sim.frame(frame))));
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
