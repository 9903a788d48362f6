//! Our DBSCAN gives linfa-clustering's clusters on the clouds of `cargo bench --bench peers`: the
//! same noise points, the same partition of the core points, and every border point in the cluster
//! of a core point within eps (which one, when several, DBSCAN leaves open).

#[path = "support/peer_clouds.rs"]
mod peer_clouds;
// The ray caster the clouds are made with (`super::scene` in `peer_clouds`).
use super::detect::scene;

use std::collections::HashMap;

use linfa::traits::Transformer;
use startrack::internals::detect::{Dbscan, NOISE};

fn dist2(a: &[f32; 3], b: &[f32; 3]) -> f64 {
    (0..3)
        .map(|k| (f64::from(a[k]) - f64::from(b[k])).powi(2))
        .sum()
}

/// Asserts the two clusterings agree as the module documentation says; returns the number of
/// clusters and of border points.
fn assert_same_clusters(cloud: &peer_clouds::PeerCloud) -> (usize, usize) {
    let points = &cloud.points;
    let mut ours = Dbscan::new(cloud.eps_m, cloud.min_points).unwrap();
    let clusters = ours.cluster(points).unwrap();
    let records =
        ndarray::Array2::from_shape_fn((points.len(), 3), |(i, k)| f64::from(points[i][k]));
    let theirs = linfa_clustering::Dbscan::params(cloud.min_points)
        .tolerance(cloud.eps_m)
        .transform(&records)
        .unwrap();
    let (labels, core) = (ours.labels(), ours.is_core());
    let mut to_theirs: Vec<Option<usize>> = vec![None; clusters];
    let mut to_ours: HashMap<usize, usize> = HashMap::new();
    for i in 0..points.len() {
        assert_eq!(
            labels[i] == NOISE,
            theirs[i].is_none(),
            "{}: noise flag of point {i}",
            cloud.name
        );
        if core[i] {
            let (a, b) = (labels[i] as usize, theirs[i].unwrap());
            assert_eq!(
                *to_theirs[a].get_or_insert(b),
                b,
                "{}: core partition",
                cloud.name
            );
            assert_eq!(
                *to_ours.entry(b).or_insert(a),
                a,
                "{}: core partition",
                cloud.name
            );
        }
    }
    assert_eq!(to_ours.len(), clusters, "{}: cluster count", cloud.name);
    // Border points: linfa's cluster must hold a core point within eps of them.
    let cell = |p: &[f32; 3]| p.map(|v| (f64::from(v) / cloud.eps_m).floor() as i64);
    let mut cores: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for i in (0..points.len()).filter(|&i| core[i]) {
        cores.entry(cell(&points[i])).or_default().push(i);
    }
    let eps2 = cloud.eps_m * cloud.eps_m;
    let mut border = 0;
    for i in (0..points.len()).filter(|&i| !core[i] && labels[i] != NOISE) {
        border += 1;
        let ours_of_theirs = to_ours[&theirs[i].unwrap()];
        let c = cell(&points[i]);
        let near = (0..27).any(|k| {
            let key = [c[0] + k / 9 - 1, c[1] + (k / 3) % 3 - 1, c[2] + k % 3 - 1];
            cores.get(&key).is_some_and(|v| {
                v.iter().any(|&j| {
                    labels[j] as usize == ours_of_theirs && dist2(&points[i], &points[j]) <= eps2
                })
            })
        });
        assert!(
            near,
            "{}: border point {i} has no core point of linfa's cluster within eps",
            cloud.name
        );
    }
    (clusters, border)
}

#[test]
fn our_clusters_are_linfas_on_the_bench_clouds() {
    for cloud in peer_clouds::all() {
        let (clusters, border) = assert_same_clusters(&cloud);
        // Not trivial: several clusters, and border points whose cluster could differ.
        assert!(
            clusters >= 3 && border > 0,
            "{}: {clusters} clusters, {border} border points",
            cloud.name
        );
    }
}
