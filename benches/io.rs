//! Reading point-cloud files: a 640×480 (307 200-point) binary xyz PCD from memory and from a file
//! (docs/design.md, "Performance": a few ms, not tens), and PCL's LZF-compressed milk.pcd and 640×480
//! table scene.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use startrack::PointCloud;
use startrack::internals::io::pcd::{read_pcd_bytes, read_pcd_file, write_binary};

/// A seeded depth-camera-like cloud: 640×480 points up to 4 m away.
fn camera_cloud() -> PointCloud {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let points = (0..640 * 480)
        .map(|_| {
            let z = rng.random_range(0.3f32..4.0);
            [
                rng.random_range(-0.7..0.7) * z,
                rng.random_range(-0.5..0.5) * z,
                z,
            ]
        })
        .collect();
    PointCloud::from_points(points)
}

fn bench_pcd(c: &mut Criterion) {
    let mut bytes = Vec::new();
    write_binary(&mut bytes, &camera_cloud()).expect("writing to memory");
    let tmp = tempfile::tempdir().expect("a temp dir");
    let file = tmp.path().join("camera.pcd");
    std::fs::write(&file, &bytes).expect("writing the bench file");

    // The floor: copying the file's bytes once (a reader must at least touch them and fill a Vec).
    c.bench_function("baseline_copy_307k_pcd_bytes", |b| {
        b.iter(|| black_box(&bytes).to_vec())
    });
    c.bench_function("pcd_binary_xyz_307k_from_bytes", |b| {
        b.iter(|| read_pcd_bytes(black_box(&bytes), &file).expect("valid PCD"))
    });
    c.bench_function("baseline_fs_read_307k_pcd_file", |b| {
        b.iter(|| std::fs::read(black_box(&file)).expect("readable"))
    });
    c.bench_function("pcd_binary_xyz_307k_from_file", |b| {
        b.iter(|| read_pcd_file(black_box(&file)).expect("valid PCD"))
    });

    // PCL's test files, vendored (origins and licence: `tests/data/README.md`).
    let pcl = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/realdata/pcl"
    ));
    for name in ["milk.pcd", "table_scene_mug_stereo_textured.pcd"] {
        let path = pcl.join(name);
        let bytes = std::fs::read(&path)
            .unwrap_or_else(|e| panic!("reading the fixture {}: {e}", path.display()));
        c.bench_function(&format!("pcd_lzf_{name}_from_bytes"), |b| {
            b.iter(|| read_pcd_bytes(black_box(&bytes), &path).expect("valid PCD"))
        });
    }
}

criterion_group!(benches, bench_pcd);
criterion_main!(benches);
