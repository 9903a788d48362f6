//! The free-space test's fill per frame (`Silhouette::fill_frame`, which skips the blocks of returns
//! that cannot reach an outline) against the full scan of every return (`Silhouette::fill`), on the
//! bench's camera and Cube frames: the detector's candidates, and the same candidates with a gap cut
//! through them so that rays pass through to the wall behind.

use crate::detect::scene::{bench_camera_frame, bench_cube_frame};
use nalgebra::Vector3;
use startrack::internals::detect::silhouette::Silhouette;
use startrack::internals::detect::views::{edge_tolerance_m, fill_cell_rad};
use startrack::{Config, Detector, Sensor};

#[test]
fn the_fill_of_each_candidate_is_that_of_the_full_scan() {
    let camera = Config::preset(Sensor::D435i);
    let cube = Config::preset(Sensor::Cube1);
    let frames = [
        (bench_camera_frame(3.5, 1), &camera),
        (bench_camera_frame(2.45, 2), &camera),
        (bench_cube_frame(), &cube),
    ];
    let (mut compared, mut see_through) = (0, 0);
    for (cloud, config) in frames {
        let mut detector = Detector::new(config, &cloud).expect("the bench floor fits");
        let candidates = detector.detect(&cloud).candidates;
        assert!(!candidates.is_empty());
        let up = detector.floor().floor_from_sensor.rotation.inverse() * Vector3::z();
        let (mut full, mut blocked) = (Silhouette::default(), Silhouette::default());
        blocked.new_frame();
        for (i, c) in candidates.iter().enumerate() {
            let points = detector.candidate_points(i);
            let range_m = c.center_floor.x.hypot(c.center_floor.y);
            let (cell, margin) = (
                fill_cell_rad(config.sensor.kind, range_m),
                edge_tolerance_m(config.sensor.kind, range_m),
            );
            // The candidate, and the candidate without the middle third of its width.
            let (lo, hi) = points.iter().fold((f32::MAX, f32::MIN), |(lo, hi), p| {
                (lo.min(p[0]), hi.max(p[0]))
            });
            let third = (hi - lo) / 3.0;
            let gapped: Vec<[f32; 3]> = points
                .iter()
                .copied()
                .filter(|p| p[0] < lo + third || p[0] > hi - third)
                .collect();
            for cluster in [points, &gapped[..]] {
                for cell in [cell, 0.5 * cell] {
                    let want = full.fill(cluster, &cloud.points, &up, cell, margin);
                    let got = blocked.fill_frame(cluster, &cloud.points, &up, cell, margin);
                    assert_eq!(got, want, "candidate {i}, {} points", cluster.len());
                    compared += usize::from(want.is_some());
                    see_through += usize::from(want.is_some_and(|f| f.see_through > 0));
                }
            }
        }
    }
    assert!(
        compared >= 16 && see_through >= 4,
        "{compared} {see_through}"
    );
}
