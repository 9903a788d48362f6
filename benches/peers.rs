//! Our DBSCAN beside linfa-clustering's (an exact DBSCAN over a k-d tree) on the same generated
//! clouds with the same (eps, min_points): a synthetic cluster mix of 100k points (0.2 m, 10), a
//! ray-cast 360° LiDAR-like sweep (0.5 m, 10) and a 640 × 480 camera-like frame (0.05 m, 10), from
//! `tests/support/peer_clouds.rs`. `tests/peers.rs` checks that both give the same clusters.
//!
//! Run: `cargo bench --bench peers` (one core: `taskset -c 1 cargo bench --bench peers`). Criterion
//! times ours; linfa, at seconds per call, is timed by the median of three calls, and the table
//! printed at the end gives both medians (ours over five calls) and their ratio.

#[path = "../tests/support/peer_clouds.rs"]
mod peer_clouds;
#[path = "../tests/support/detect_scene.rs"]
mod scene;

use criterion::{Criterion, criterion_group, criterion_main};
use linfa::ParamGuard;
use linfa::traits::Transformer;
use startrack::internals::detect::Dbscan;

/// The cloud as the f64 rows linfa takes.
fn rows(points: &[[f32; 3]]) -> ndarray::Array2<f64> {
    ndarray::Array2::from_shape_fn((points.len(), 3), |(i, k)| f64::from(points[i][k]))
}

/// The median of `rounds` timed calls, in ms.
fn median_ms(rounds: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..rounds)
        .map(|_| {
            let start = std::time::Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn benches(c: &mut Criterion) {
    let mut table = Vec::new();
    let clouds = peer_clouds::all();
    for cloud in &clouds {
        eprintln!("{}: {} points", cloud.name, cloud.points.len());
    }
    for cloud in clouds {
        let mut ours = Dbscan::new(cloud.eps_m, cloud.min_points).expect("valid parameters");
        let records = rows(&cloud.points);
        let linfa = linfa_clustering::Dbscan::params(cloud.min_points)
            .tolerance(cloud.eps_m)
            .check()
            .expect("valid parameters");
        let mut group = c.benchmark_group(format!("peers/{}", cloud.name));
        group.sample_size(20);
        group.bench_function("startrack", |b| {
            b.iter(|| {
                ours.cluster(std::hint::black_box(&cloud.points))
                    .expect("in range")
            })
        });
        group.finish();
        // linfa takes seconds per call: the median of three calls, and ours the same way, for the
        // ratio (criterion keeps its own numbers for ours).
        let a = median_ms(5, || {
            std::hint::black_box(ours.cluster(&cloud.points).expect("in range"));
        });
        let b = median_ms(3, || {
            std::hint::black_box(linfa.transform(&records));
        });
        table.push((
            cloud.name,
            cloud.points.len(),
            cloud.eps_m,
            ours.clusters(),
            a,
            b,
        ));
    }
    eprintln!("| cloud | points | eps, min | clusters | startrack ms | linfa ms | ratio |");
    for (name, n, eps, k, a, b) in table {
        eprintln!(
            "| {name} | {n} | {eps}, 10 | {k} | {a:.1} | {b:.1} | {:.1}x |",
            b / a
        );
    }
}

criterion_group! {
    name = peers;
    config = Criterion::default().measurement_time(std::time::Duration::from_secs(3));
    targets = benches
}
criterion_main!(peers);
