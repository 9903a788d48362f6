//! DBSCAN against an O(n²) oracle on random clouds, edge cases, and order invariance (proptest).
use super::*;
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

thread_local! {
    /// How often each path ran in this thread's oracle checks: [sparse, dense, very dense].
    static PATHS: std::cell::RefCell<[usize; 3]> = const { std::cell::RefCell::new([0; 3]) };
}

/// O(n²) DBSCAN with an eps² per point, a pair being neighbours within the larger of its two:
/// (labels, core flags), clusters numbered in order of their first core point.
fn brute_force_pairs(
    points: &[[f32; 3]],
    eps2: &[f64],
    min_points: usize,
) -> (Vec<i32>, Vec<bool>) {
    let n = points.len();
    let nbrs: Vec<Vec<usize>> = (0..n)
        .map(|i| {
            (0..n)
                .filter(|&j| dist2(&points[i], &points[j]) <= eps2[i].max(eps2[j]))
                .collect()
        })
        .collect();
    let core: Vec<bool> = nbrs.iter().map(|v| v.len() >= min_points).collect();
    let mut labels = vec![NOISE; n];
    let mut next = 0;
    for s in 0..n {
        if !core[s] || labels[s] != NOISE {
            continue;
        }
        let mut stack = vec![s];
        labels[s] = next;
        while let Some(i) = stack.pop() {
            for &j in &nbrs[i] {
                if labels[j] == NOISE {
                    labels[j] = next;
                    if core[j] {
                        stack.push(j);
                    }
                }
            }
        }
        next += 1;
    }
    (labels, core)
}

/// Asserts the grid result equals the brute force one: same core points, same noise, the same
/// partition of core points, and every border point in the cluster of a core point within eps.
/// Returns (clusters, noise points, border points) so callers can check the case was not trivial.
pub(crate) fn assert_matches_brute_force(
    points: &[[f32; 3]],
    eps_m: f64,
    min_points: usize,
) -> (usize, usize, usize) {
    let mut dbscan = Dbscan::new(eps_m, min_points).unwrap();
    assert_matches(&mut dbscan, points, &vec![eps_m * eps_m; points.len()])
}

/// [`assert_matches_brute_force`] for a built clusterer whose points have eps² `eps2` each.
fn assert_matches(dbscan: &mut Dbscan, points: &[[f32; 3]], eps2: &[f64]) -> (usize, usize, usize) {
    let min_points = dbscan.min_points();
    let clusters = dbscan.cluster(points).unwrap();
    PATHS.with(|p| p.borrow_mut()[usize::from(dbscan.path)] += 1);
    let (want, want_core) = brute_force_pairs(points, eps2, min_points);
    let got = dbscan.labels();
    assert_eq!(dbscan.is_core(), &want_core[..], "core flags");
    let want_clusters = want.iter().copied().max().map_or(0, |m| (m + 1) as usize);
    assert_eq!(clusters, want_clusters, "cluster count");
    let mut map = vec![NOISE; clusters];
    let mut back = vec![NOISE; clusters];
    for i in 0..points.len() {
        assert_eq!(got[i] == NOISE, want[i] == NOISE, "noise flag of point {i}");
        if want_core[i] {
            let (g, w) = (got[i] as usize, want[i] as usize);
            assert!(
                map[w] == NOISE || map[w] == g as i32,
                "core partition differs"
            );
            assert!(
                back[g] == NOISE || back[g] == w as i32,
                "core partition differs"
            );
            map[w] = g as i32;
            back[g] = w as i32;
        }
    }
    for i in 0..points.len() {
        if got[i] != NOISE && !want_core[i] {
            let ok = (0..points.len()).any(|j| {
                want_core[j]
                    && got[j] == got[i]
                    && dist2(&points[i], &points[j]) <= eps2[i].max(eps2[j])
            });
            assert!(
                ok,
                "border point {i} is not near a core point of its cluster"
            );
        }
    }
    // Members list the labels.
    let mut total = 0;
    for k in 0..clusters {
        for &m in dbscan.members(k) {
            assert_eq!(got[m as usize], k as i32);
        }
        total += dbscan.members(k).len();
    }
    assert_eq!(total, got.iter().filter(|&&l| l != NOISE).count());
    let noise = got.iter().filter(|&&l| l == NOISE).count();
    let border = (0..points.len())
        .filter(|&i| got[i] != NOISE && !want_core[i])
        .count();
    (clusters, noise, border)
}

/// Gaussian blobs of various densities plus uniform noise in a 1 m cube.
pub(crate) fn random_cloud(
    seed: u64,
    blobs: usize,
    per_blob: usize,
    noise: usize,
) -> Vec<[f32; 3]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for _ in 0..blobs {
        let c = [
            rng.random::<f64>(),
            rng.random::<f64>(),
            rng.random::<f64>(),
        ];
        let sigma = rng.random_range(0.01..0.06);
        for _ in 0..per_blob {
            // Box-Muller per axis.
            let p: [f32; 3] = std::array::from_fn(|i| {
                let (u1, u2): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random());
                let g = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                (c[i] + sigma * g) as f32
            });
            out.push(p);
        }
    }
    for _ in 0..noise {
        out.push([rng.random(), rng.random(), rng.random()]);
    }
    out
}

#[test]
fn empty_cloud_has_no_cluster() {
    let mut d = Dbscan::new(0.03, 30).unwrap();
    assert_eq!(d.cluster(&[]).unwrap(), 0);
    assert!(d.labels().is_empty() && d.members(0).is_empty());
}

#[test]
fn one_point() {
    let mut d = Dbscan::new(0.03, 1).unwrap();
    assert_eq!(d.cluster(&[[1.0, 2.0, 3.0]]).unwrap(), 1);
    assert_eq!(d.labels(), &[0]);
    let mut d = Dbscan::new(0.03, 2).unwrap();
    assert_eq!(d.cluster(&[[1.0, 2.0, 3.0]]).unwrap(), 0);
    assert_eq!(d.labels(), &[NOISE]);
}

#[test]
fn bad_parameters_and_huge_extents_are_errors() {
    assert!(Dbscan::new(0.0, 3).is_err());
    assert!(Dbscan::new(f64::NAN, 3).is_err());
    assert!(Dbscan::new(0.1, 0).is_err());
    let mut d = Dbscan::new(0.03, 2).unwrap();
    let far = [[0.0, 0.0, 0.0], [1e9, 0.0, 0.0]];
    assert!(matches!(d.cluster(&far), Err(DbscanError::TooLarge { .. })));
    // Still usable afterwards.
    assert_eq!(d.cluster(&[[0.0; 3], [0.01, 0.0, 0.0]]).unwrap(), 1);
}

#[test]
fn self_is_counted_and_eps_is_inclusive() {
    // Three points 0.03 apart on a line: the middle has 3 neighbours (itself included).
    let pts = [[0.0, 0.0, 0.0], [0.03, 0.0, 0.0], [0.06, 0.0, 0.0]];
    let mut d = Dbscan::new(0.0300001, 3).unwrap();
    assert_eq!(d.cluster(&pts).unwrap(), 1);
    assert_eq!(d.is_core(), &[false, true, false]);
    assert_eq!(d.labels(), &[0, 0, 0]);
    let mut d = Dbscan::new(0.0300001, 4).unwrap();
    assert_eq!(d.cluster(&pts).unwrap(), 0);
}

#[test]
fn duplicates_in_one_cell() {
    let pts = vec![[0.5f32, 0.5, 0.5]; 40];
    let mut d = Dbscan::new(0.03, 30).unwrap();
    assert_eq!(d.cluster(&pts).unwrap(), 1);
    assert!(d.is_core().iter().all(|&c| c));
    assert_eq!(d.members(0).len(), 40);
}

#[test]
fn matches_brute_force_on_random_clouds() {
    let (mut multi, mut noise, mut border) = (0, 0, 0);
    for seed in 0..6u64 {
        let pts = random_cloud(seed, 6, 250, 400);
        for (eps, min_points) in [(0.03, 30), (0.02, 5), (0.05, 10), (0.08, 60), (0.01, 2)] {
            let (k, n, b) = assert_matches_brute_force(&pts, eps, min_points);
            multi += usize::from(k > 1);
            noise += n;
            border += b;
        }
    }
    // The cases exercise several clusters, noise and border points.
    assert!(
        multi >= 20 && noise > 1000 && border > 100,
        "{multi} {noise} {border}"
    );
}

#[test]
fn matches_brute_force_on_a_dense_surface() {
    // A 3.5 mm grid on two planes, like a depth camera's view of a box at 1.5 m.
    let mut pts = Vec::new();
    for i in 0..60 {
        for j in 0..60 {
            pts.push([i as f32 * 0.0035, j as f32 * 0.0035, 1.5]);
            pts.push([0.0, i as f32 * 0.0035, 1.5 + j as f32 * 0.0035]);
        }
    }
    pts.extend(
        random_cloud(9, 0, 0, 300)
            .iter()
            .map(|p| [p[0] * 0.3, p[1] * 0.3, 1.4 + p[2] * 0.3]),
    );
    let (k, _, _) = assert_matches_brute_force(&pts, 0.03, 30);
    assert_eq!(k, 1);
    let (_, noise, border) = assert_matches_brute_force(&pts, 0.01, 25);
    assert!(noise >= 250 && border > 0, "{noise} {border}");
}

#[test]
fn buffers_are_reused_across_frames() {
    let mut d = Dbscan::new(0.03, 10).unwrap();
    let big = random_cloud(1, 5, 400, 200);
    let small = random_cloud(2, 2, 100, 50);
    d.cluster(&big).unwrap();
    let cap = (
        d.sorted.capacity(),
        d.nbrs.capacity(),
        d.table.slots.capacity(),
    );
    // A frame after a larger one finds the buffers holding the larger frame's values: the result
    // is still that of a fresh clusterer.
    let surface = {
        let mut s = random_cloud(4, 3, 300, 100);
        s.truncate(700);
        s
    };
    for cloud in [&small, &big, &surface, &small] {
        let k = d.cluster(cloud).unwrap();
        let mut fresh = Dbscan::new(0.03, 10).unwrap();
        assert_eq!(fresh.cluster(cloud).unwrap(), k);
        assert_eq!(fresh.labels(), d.labels());
        assert_eq!(fresh.is_core(), d.is_core());
    }
    d.cluster(&big).unwrap();
    assert_eq!(
        cap,
        (
            d.sorted.capacity(),
            d.nbrs.capacity(),
            d.table.slots.capacity()
        )
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    /// Core and noise sets do not depend on the order of the points; clusters equal up to border points.
    #[test]
    fn core_and_noise_do_not_depend_on_order(seed in 0u64..10_000, shuffle in 0u64..10_000,
                                             eps in 0.02f64..0.07, min_points in 2usize..40) {
        let pts = random_cloud(seed, 4, 150, 200);
        let mut order: Vec<usize> = (0..pts.len()).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(shuffle);
        for i in (1..order.len()).rev() {
            order.swap(i, rng.random_range(0..=i));
        }
        let shuffled: Vec<[f32; 3]> = order.iter().map(|&i| pts[i]).collect();
        let mut a = Dbscan::new(eps, min_points).unwrap();
        let mut b = Dbscan::new(eps, min_points).unwrap();
        let ka = a.cluster(&pts).unwrap();
        let kb = b.cluster(&shuffled).unwrap();
        prop_assert_eq!(ka, kb);
        let mut map = vec![NOISE; ka];
        for (new, &old) in order.iter().enumerate() {
            prop_assert_eq!(a.is_core()[old], b.is_core()[new]);
            prop_assert_eq!(a.labels()[old] == NOISE, b.labels()[new] == NOISE);
            if a.is_core()[old] {
                let (la, lb) = (a.labels()[old] as usize, b.labels()[new]);
                prop_assert!(map[la] == NOISE || map[la] == lb);
                map[la] = lb;
            }
        }
    }
}

#[test]
fn radix_sort_orders_packed_indices_like_a_comparison_sort() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    // Narrow axes (the counting passes) and one axis wider than 2^16 cells (the fallback).
    for wide in [false, true] {
        let span = if wide { 1 << 20 } else { 300 };
        let mut pairs: Vec<(u64, u32)> = Vec::new();
        let mut seen = std::collections::HashSet::new();
        while pairs.len() < 2000 {
            let k = [
                rng.random_range(0..span),
                rng.random_range(0..40),
                rng.random_range(0..700),
            ];
            let key = pack(k);
            if seen.insert(key) {
                pairs.push((key, pairs.len() as u32));
            }
        }
        let mut want = pairs.clone();
        want.sort_unstable();
        let (mut scratch, mut counts) = (Vec::new(), Vec::new());
        sort_by_key_radix(&mut pairs, &mut scratch, &mut counts);
        assert_eq!(pairs, want, "wide {wide}");
    }
}

#[test]
fn the_oracle_checks_every_path() {
    // The dense surface at two radii and a uniform cloud: very dense, dense and sparse.
    let mut surface = Vec::new();
    for i in 0..40 {
        for j in 0..40 {
            surface.push([i as f32 * 0.0035, j as f32 * 0.0035, 1.5]);
            surface.push([0.0, i as f32 * 0.0035, 1.5 + j as f32 * 0.0035]);
        }
    }
    let before = PATHS.with(|p| *p.borrow());
    assert_matches_brute_force(&surface, 0.03, 30);
    assert_matches_brute_force(&surface, 0.012, 10);
    assert_matches_brute_force(&random_cloud(3, 0, 0, 600), 0.06, 4);
    let after = PATHS.with(|p| *p.borrow());
    for path in 0..3 {
        assert!(
            after[path] > before[path],
            "path {path} not run: {before:?} -> {after:?}"
        );
    }
}

/// An eps table rising from `eps0_m` at `from_m` by `slope` per metre of range (linear, or with
/// `square` as the square of range beyond `from_m`), flat before.
fn rising_table(
    depth_axis: Option<[f64; 3]>,
    eps0_m: f64,
    from_m: f64,
    slope: f64,
    square: bool,
) -> RangeEps {
    let eps: Vec<f64> = (0..=600)
        .map(|i| {
            let r = i as f64 * 0.01;
            let x = (r - from_m).max(0.0);
            eps0_m + slope * if square { x * x } else { x }
        })
        .collect();
    RangeEps::new(depth_axis, 0.0, 0.01, eps).unwrap()
}

/// Per-point eps² of `points` under `table`.
fn eps2_by_range(table: &RangeEps, points: &[[f32; 3]]) -> Vec<f64> {
    points
        .iter()
        .map(|p| table.eps_at(table.range_m(p)).powi(2))
        .collect()
}

#[test]
fn range_tables_that_are_not_usable_are_errors() {
    assert!(RangeEps::new(None, 0.0, 0.0, vec![0.03]).is_err());
    assert!(RangeEps::new(None, 0.0, 0.01, vec![]).is_err());
    assert!(RangeEps::new(None, 0.0, 0.01, vec![0.03, 0.02]).is_err());
    assert!(RangeEps::new(None, 0.0, 0.01, vec![0.03, f64::NAN]).is_err());
    assert!(RangeEps::new(Some([0.0; 3]), 0.0, 0.01, vec![0.03]).is_err());
    let t = RangeEps::new(Some([0.0, 0.0, 2.0]), 1.0, 0.5, vec![0.02, 0.04]).unwrap();
    // Depth along the normalised axis; eps clamped outside the table, linear inside.
    assert_eq!(t.range_m(&[3.0, 4.0, 1.25]), 1.25);
    assert_eq!(t.eps_at(0.0), 0.02);
    assert!((t.eps_at(1.25) - 0.03).abs() < 1e-12);
    assert_eq!(t.eps_at(9.0), 0.04);
}

#[test]
fn one_eps_by_range_is_the_one_eps_result() {
    // A flat table: exactly the one-eps clusterer's labels and core flags.
    let pts = random_cloud(11, 5, 200, 300);
    let flat = RangeEps::new(None, 0.0, 0.1, vec![0.03; 40]).unwrap();
    let mut by_range = Dbscan::with_range_eps(flat, 10).unwrap();
    let mut fixed = Dbscan::new(0.03, 10).unwrap();
    assert_eq!(
        by_range.cluster(&pts).unwrap(),
        fixed.cluster(&pts).unwrap()
    );
    assert_eq!(by_range.labels(), fixed.labels());
    assert_eq!(by_range.is_core(), fixed.is_core());
    assert!(by_range.cluster(&[]).is_ok_and(|k| k == 0));
}

#[test]
fn eps_by_range_matches_brute_force_across_shells() {
    // Blobs along 1–5 m of range (LiDAR-like: range from the origin) and of depth (camera-like),
    // with eps rising fast enough that the cloud needs several shells.
    let (mut multi, mut noise, mut border, mut shells) = (0, 0, 0, 0);
    for seed in 0..4u64 {
        let base = random_cloud(20 + seed, 8, 120, 300);
        let pts: Vec<[f32; 3]> = base
            .iter()
            .map(|p| [p[0] * 0.6 - 0.3, p[1] * 0.6 - 0.3, 1.0 + p[2] * 4.0])
            .collect();
        for (axis, square) in [(None, false), (Some([0.0, 0.0, 1.0]), true)] {
            let table = rising_table(axis, 0.02, 1.5, if square { 0.01 } else { 0.02 }, square);
            let eps2 = eps2_by_range(&table, &pts);
            for min_points in [4, 12] {
                let mut d = Dbscan::with_range_eps(table.clone(), min_points).unwrap();
                let (k, n, b) = assert_matches(&mut d, &pts, &eps2);
                shells = shells.max(d.shells.bounds.len());
                multi += usize::from(k > 1);
                noise += n;
                border += b;
            }
        }
    }
    assert!(
        shells >= 3 && multi >= 12 && noise > 500 && border > 50,
        "{shells} {multi} {noise} {border}"
    );
}

#[test]
fn eps_by_range_matches_brute_force_on_a_receding_surface() {
    // A camera-like 3 mm grid on a floor strip receding from 1 m to 3.2 m in depth, and a wall at
    // its end: dense and very dense grid runs inside the shells.
    let mut pts = Vec::new();
    for i in 0..12 {
        for j in 0..734 {
            pts.push([i as f32 * 0.003, 0.5, 1.0 + j as f32 * 0.003]);
        }
    }
    for i in 0..40 {
        for j in 0..40 {
            pts.push([i as f32 * 0.004, 0.5 - j as f32 * 0.004, 3.2]);
        }
    }
    let table = rising_table(Some([0.0, 0.0, 1.0]), 0.012, 1.8, 0.02, true);
    let eps2 = eps2_by_range(&table, &pts);
    let before = PATHS.with(|p| *p.borrow());
    for min_points in [30, 200] {
        let mut d = Dbscan::with_range_eps(table.clone(), min_points).unwrap();
        assert_matches(&mut d, &pts, &eps2);
        assert!(d.shells.bounds.len() >= 2, "{:?}", d.shells.bounds);
    }
    let after = PATHS.with(|p| *p.borrow());
    assert!(
        after[1] + after[2] > before[1] + before[2],
        "{before:?} -> {after:?}"
    );
}
