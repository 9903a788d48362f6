//! Recording readers: PointCloud2 decoding of a D435i-sized organized cloud (the fast path without
//! and with a per-point `time`, and the general path), and streaming frames out of an MCAP written by
//! `McapRecorder`.
//!
//! Run: `cargo bench --bench bags`.

use criterion::{Criterion, criterion_group, criterion_main};
use startrack::PointCloud;
use startrack::internals::io::cdr::{Encoder, Encoding};
use startrack::internals::io::pointcloud2::PointCloud2;
use startrack::io::OpenOptions;
use startrack::io::{McapRecorder, Recorder};

/// An organized 848×480 cloud, x y z float32 (point_step 16), a third of the pixels invalid (0,0,0);
/// with `time`, a FLOAT32 `time` in the padding at offset 12 (float32 only).
fn d435i_cloud(float64: bool, time: bool) -> Vec<u8> {
    let (w, h) = (848u32, 480u32);
    let (size, ty, step) = if float64 {
        (8, 8u8, 32u32)
    } else {
        (4, 7u8, 16u32)
    };
    let mut e = Encoder::new();
    e.header(1.0, "camera_depth_optical_frame");
    e.u32(h);
    e.u32(w);
    e.sequence_len(if time { 4 } else { 3 });
    for (k, name) in ["x", "y", "z"].iter().enumerate() {
        e.string(name);
        e.u32(k as u32 * size);
        e.u8(ty);
        e.u32(1);
    }
    if time {
        e.string("time");
        e.u32(12);
        e.u8(7);
        e.u32(1);
    }
    e.bool(false);
    e.u32(step);
    e.u32(step * w);
    e.sequence_len((step * w * h) as usize);
    for v in 0..h {
        for u in 0..w {
            let valid = (u + v) % 3 != 0;
            let z = if valid {
                1.0 + f64::from(u) * 1e-3
            } else {
                0.0
            };
            let p = [
                z * (f64::from(u) - 424.0) / 425.0,
                z * (f64::from(v) - 239.0) / 425.0,
                z,
            ];
            let mut b = Vec::with_capacity(step as usize);
            for c in p {
                if float64 {
                    b.extend_from_slice(&c.to_le_bytes());
                } else {
                    b.extend_from_slice(&(c as f32).to_le_bytes());
                }
            }
            if time {
                b.extend_from_slice(&((u as f32 - 424.0) * 1e-4).to_le_bytes());
            }
            b.resize(step as usize, 0);
            e.raw(&b);
        }
    }
    e.bool(false);
    e.as_bytes().to_vec()
}

fn decode(c: &mut Criterion) {
    for (name, float64, time) in [
        ("pointcloud2_848x480_f32_fast_path", false, false),
        ("pointcloud2_848x480_f32_fast_path_with_time", false, true),
        ("pointcloud2_848x480_f64", true, false),
    ] {
        let bytes = d435i_cloud(float64, time);
        let mut cloud = PointCloud::default();
        c.bench_function(name, |b| {
            b.iter(|| {
                let msg = PointCloud2::parse(&bytes, Encoding::Cdr).expect("valid message");
                msg.decode_into(&mut cloud).expect("valid cloud");
                cloud.len()
            })
        });
    }
}

fn stream(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("bench.mcap");
    let mut rec = McapRecorder::create(&path).expect("create");
    let cloud = PointCloud::from_points(
        (0..12_000)
            .map(|i| [i as f32 * 1e-3, 2.0 + (i % 97) as f32 * 0.01, -0.5])
            .collect(),
    );
    for i in 0..50 {
        rec.write_cloud("/points", "lidar", f64::from(i) * 0.1, &cloud)
            .expect("write");
    }
    rec.finish().expect("finish");
    c.bench_function("mcap_zstd_50_frames_of_12k_points", |b| {
        b.iter(|| {
            let source = startrack::io::open(&path, &OpenOptions::default()).expect("open");
            source.map(|f| f.expect("frame").cloud.len()).sum::<usize>()
        })
    });
}

criterion_group!(benches, decode, stream);
criterion_main!(benches);
