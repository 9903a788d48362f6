//! The three generated clouds of `cargo bench --bench peers` and of the peer-equality test
//! (`tests/peers.rs`), each with its DBSCAN parameters: a synthetic cluster mix, a ray-cast
//! LiDAR-like sweep and a camera-like frame, all seeded (no third-party data). Shared through
//! `#[path]`, with the ray caster of `tests/support/detect_scene.rs` (which the including crate
//! declares as `scene`).
#![allow(dead_code)]

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::scene::{Pinhole, Pose, Scene, Solid, camera_frame, lidar_frame};

/// A named cloud and the (eps_m, min_points) it is clustered with.
pub struct PeerCloud {
    pub name: &'static str,
    pub points: Vec<[f32; 3]>,
    pub eps_m: f64,
    pub min_points: usize,
}

/// `n` points: 90 % in 50 Gaussian blobs (σ 0.1–0.6 m) in a 40 × 40 × 10 m box, 10 % uniform noise
/// in it; clustered at (0.2, 10).
pub fn cluster_mix(n: usize, seed: u64) -> PeerCloud {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let size = [40.0, 40.0, 10.0];
    let blobs: Vec<([f64; 3], f64)> = (0..50)
        .map(|_| {
            let c = size.map(|s| rng.random::<f64>() * s);
            (c, rng.random_range(0.1..0.6))
        })
        .collect();
    let mut points = Vec::with_capacity(n);
    for i in 0..n {
        if i % 10 == 9 {
            points.push(size.map(|s| (rng.random::<f64>() * s) as f32));
            continue;
        }
        let (c, sigma) = blobs[i % blobs.len()];
        points.push(std::array::from_fn(|k| {
            let (u1, u2): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random());
            let g = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            (c[k] + sigma * g) as f32
        }));
    }
    PeerCloud {
        name: "cluster_mix_100k",
        points,
        eps_m: 0.2,
        min_points: 10,
    }
}

/// A room-like scene: boxes, cylinders and a wall on the floor.
fn room() -> Scene {
    let mut solids = vec![Solid::WallX { x_m: 12.0 }];
    for i in 0..12 {
        let a = i as f64 * 0.52;
        let r = 2.0 + (i % 4) as f64 * 2.2;
        solids.push(if i % 3 == 0 {
            Solid::Cylinder {
                center: [r * a.cos(), r * a.sin()],
                radius_m: 0.2 + 0.05 * (i % 3) as f64,
                height_m: 0.4 + 0.3 * (i % 4) as f64,
            }
        } else {
            Solid::Box {
                center: [r * a.cos(), r * a.sin()],
                yaw_rad: a,
                size_m: [0.5 + 0.1 * (i % 5) as f64, 0.4, 0.3 + 0.4 * (i % 3) as f64],
            }
        });
    }
    Scene {
        solids,
        robot: Some(1),
    }
}

/// A 360° sweep of 64 lines over ±15° at 0.13° from 1.7 m up, 2 cm range noise; clustered at
/// (0.5, 10).
pub fn lidar_sweep(seed: u64) -> PeerCloud {
    let deg = std::f64::consts::PI / 180.0;
    let cloud = lidar_frame(
        &room(),
        &Pose::cube(1.7, 0.0),
        180.0 * deg,
        0.13 * deg,
        15.0 * deg,
        64,
        0.5,
        0.02,
        seed,
    );
    PeerCloud {
        name: "lidar_sweep",
        points: cloud.points,
        eps_m: 0.5,
        min_points: 10,
    }
}

/// A 640 × 480 depth-camera frame of the room from 1.2 m up, pitched down 26°, 1 cm depth noise,
/// depths to 8 m; clustered at (0.05, 10).
pub fn camera(seed: u64) -> PeerCloud {
    let k = Pinhole {
        width: 640,
        height: 480,
        fx: 385.0,
        fy: 385.0,
        cx: 320.0,
        cy: 240.0,
    };
    let cloud = camera_frame(&room(), &Pose::camera(1.2, 0.45), &k, 0.01, 8.0, seed);
    PeerCloud {
        name: "camera_640x480",
        points: cloud.points,
        eps_m: 0.05,
        min_points: 10,
    }
}

/// The three clouds of the bench.
pub fn all() -> Vec<PeerCloud> {
    vec![cluster_mix(100_000, 1), lidar_sweep(2), camera(3)]
}
