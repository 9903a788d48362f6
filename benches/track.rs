//! Criterion benches of the tracker's hot paths: one IEKF update (information form) with 60 contour
//! points, paper and reference presets, and one predict. Seeded synthetic input: a 0.17 m circle seen
//! from one side, 2 cm noise, the prior from the previous frame of a converged track.
//!
//! `cargo bench --bench track`

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector2;
use rand::{RngExt, SeedableRng};
use startrack::RobotModel;
use startrack::config::{TrackerConfig, TrackerPreset};
use startrack::track::{IekfOptions, Model, Tracker, predict, update};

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

criterion_group!(benches, bench);
criterion_main!(benches);
