//! Bounded memory: the detector's per-frame buffers stop growing once they have seen the largest
//! frame, so a long recording runs in constant memory (checked by their capacities, not by timing).

use startrack::sim::{self, Scenario, Trajectory};
use startrack::{Config, Pipeline, Sensor};

/// The detector's reserved bytes after each frame of one pass over `scenario`'s frames.
fn reserved_after_each_frame(pipeline: &mut Pipeline, scenario: &Scenario) -> Vec<usize> {
    sim::run(scenario)
        .expect("the scenario is valid")
        .map(|(frame, _)| {
            pipeline
                .step(&frame, &mut ())
                .expect("the frame is detected");
            pipeline.detector().expect("set up").reserved_bytes()
        })
        .collect()
}

#[test]
fn detector_buffers_do_not_grow_across_frames() {
    let scenario = Scenario {
        duration_s: 0.5,
        ..Scenario::preset(Sensor::D435i, Trajectory::turn())
    };
    // Detection only: the tracker would refuse the second pass's stamps, which start again at 0.
    let mut pipeline = Pipeline::detect_only(&Config::preset(Sensor::D435i));
    let first = reserved_after_each_frame(&mut pipeline, &scenario);
    // The same frames again: every buffer has already grown to them, so none grows.
    let second = reserved_after_each_frame(&mut pipeline, &scenario);
    let most = *first.iter().max().unwrap();
    assert!(first.len() >= 10, "{} frames", first.len());
    assert!(
        second.iter().all(|&b| b == most),
        "reserved bytes grew: first pass {first:?}, second pass {second:?}"
    );
    // Not vacuous: the buffers hold a frame's worth of points (at least 16 bytes per kept point).
    assert!(most > 100_000, "{most} bytes reserved");
}
