//! Criterion benches of the tracker's hot paths: one IEKF update (information form) with 60 contour
//! points, paper and reference presets, and one predict. Seeded synthetic input: a 0.17 m circle seen
//! from one side, 2 cm noise, the prior from the previous frame of a converged track. Track
//! management: the assignment of 10 candidates to 5 tracks, and one frame with one robot through the
//! single-track path (contour + `Tracker`) and through the `TrackManager`
//! (`examples/step_instructions.rs` counts their instructions under callgrind).
//!
//! `cargo bench --bench track`

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector2;
use rand::{RngExt, SeedableRng};
use startrack::RobotModel;
use startrack::internals::track::{Assigner, ContourExtractor, IekfOptions, predict, update};
use startrack::{FloorFrame, Plane};
use startrack::{Model, Offer, TrackManager, Tracker};
use startrack::{TrackerConfig, TrackerPreset};

fn points(c: Vector2<f64>, m: usize, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<Vector2<f64>> {
    let towards = (-c).y.atan2(-c.x);
    (0..m)
        .map(|j| {
            let a = towards - std::f64::consts::FRAC_PI_2
                + std::f64::consts::PI * (j as f64 + 0.5) / m as f64;
            let mut g = || (rng.random::<f64>() - 0.5) * 0.04 * 3f64.sqrt();
            Vector2::new(c.x + 0.17 * a.cos() + g(), c.y + 0.17 * a.sin() + g())
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let robot = RobotModel::turtlebot4();
    for preset in [TrackerPreset::Paper, TrackerPreset::Reference] {
        let config: TrackerConfig = preset.config();
        let model = Model::new(&config, &robot).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        // A converged track: 50 frames at 10 Hz of a circle moving at 0.2 m/s.
        let mut tracker = Tracker::new(&config, &robot).unwrap();
        let centre = |k: usize| Vector2::new(2.0, -1.0 + 0.02 * k as f64);
        for k in 0..50 {
            let pts = points(centre(k), 60, &mut rng);
            tracker.step(k, k as f64 * 0.1, Some(&pts)).unwrap();
        }
        let posterior = tracker.estimate().unwrap().clone();
        let prior = predict(&posterior, 0.1, &model).unwrap();
        let pts = points(centre(50), 60, &mut rng);
        let options = IekfOptions {
            max_iterations: config.max_iterations,
            tolerance: config.tolerance,
            stop: config.stop,
        };
        let it = update(&prior, &pts, &model, &options).unwrap().iterations;
        eprintln!(
            "{}: update with 60 points takes {it} iteration(s)",
            preset.name()
        );
        c.bench_function(&format!("update_60_points_{}", preset.name()), |b| {
            b.iter(|| update(std::hint::black_box(&prior), &pts, &model, &options).unwrap())
        });
        if preset == TrackerPreset::Paper {
            c.bench_function("predict", |b| {
                b.iter(|| predict(std::hint::black_box(&posterior), 0.1, &model).unwrap())
            });
        }
    }
}

/// Sensor-frame points (Cube convention, floor at z = −1) of the sensor-facing half of a 0.17 m
/// cylinder at floor (x, y), 4 cm high, 600 points with 1 cm noise.
fn robot_cluster(x: f64, y: f64, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<[f32; 3]> {
    let towards = (-y).atan2(-x);
    (0..600)
        .map(|j| {
            let a = towards + std::f64::consts::PI * (j as f64 / 599.0 - 0.5);
            let mut g = || (rng.random::<f64>() - 0.5) * 0.02 * 3f64.sqrt();
            let (px, py) = (x + 0.17 * a.cos() + g(), y + 0.17 * a.sin() + g());
            let z = 0.02 + 0.06 * (j % 7) as f64 / 6.0;
            [(-py) as f32, px as f32, (z - 1.0) as f32]
        })
        .collect()
}

fn bench_management(c: &mut Criterion) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let (tracks, candidates) = (5, 10);
    let costs: Vec<Option<f64>> = (0..tracks * candidates)
        .map(|_| rng.random_bool(0.5).then(|| rng.random_range(0.0..9.0)))
        .collect();
    let mut assigner = Assigner::default();
    let mut out = Vec::new();
    c.bench_function("assign_10_candidates_5_tracks", |b| {
        b.iter(|| {
            assigner.assign(
                std::hint::black_box(&costs),
                tracks,
                candidates,
                10.0,
                &mut out,
            )
        })
    });

    let robot = RobotModel::turtlebot4();
    let config = TrackerConfig::default();
    let plane = Plane::from_coefficients([0.0, 0.0, 1.0, 1.0]).unwrap();
    let floor = FloorFrame::new(&plane, &nalgebra::Vector3::y()).unwrap();
    let cluster = robot_cluster(2.0, 0.0, &mut rng);
    let offer = [Offer {
        centre_m: [2.05, 0.0],
        cost: 0.2,
        points: &cluster,
        times: None,
        part: false,
    }];
    let extractor = ContourExtractor::new(&config, &robot);
    let mut tracker = Tracker::new(&config, &robot).unwrap();
    let mut manager = TrackManager::new(&config, &robot).unwrap();
    for k in 0..10 {
        let contour = extractor.extract(&cluster, None, &floor, None);
        tracker
            .step(k, k as f64 * 0.1, Some(&contour.points))
            .unwrap();
        manager.step(k, k as f64 * 0.1, &offer, &floor).unwrap();
    }
    let mut k = 10;
    c.bench_function("frame_one_robot_tracker", |b| {
        b.iter(|| {
            k += 1;
            let prediction = tracker.predict(k, k as f64 * 0.1).unwrap();
            let gate = prediction.estimate().map(|e| (e, tracker.model()));
            let contour = extractor.extract(&cluster, None, &floor, gate);
            tracker.update_points(prediction, Some(&contour.points))
        })
    });
    let mut k = 10;
    c.bench_function("frame_one_robot_manager", |b| {
        b.iter(|| {
            k += 1;
            manager.step(k, k as f64 * 0.1, &offer, &floor).unwrap()
        })
    });
    // The same with the Cube preset's sensor noise model: per-point covariances in the contour and
    // the update.
    let noisy = TrackerConfig {
        noise: startrack::Config::preset(startrack::Sensor::Cube1)
            .tracker
            .noise,
        ..TrackerConfig::default()
    };
    let mut manager = TrackManager::new(&noisy, &robot).unwrap();
    for k in 0..10 {
        manager.step(k, k as f64 * 0.1, &offer, &floor).unwrap();
    }
    let mut k = 10;
    c.bench_function("frame_one_robot_manager_sensor_noise", |b| {
        b.iter(|| {
            k += 1;
            manager.step(k, k as f64 * 0.1, &offer, &floor).unwrap()
        })
    });
}

criterion_group!(benches, bench, bench_management);
criterion_main!(benches);
