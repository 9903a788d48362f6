//! Integration tests of the GP-EOT tracker: the golden vectors of `tests/data/golden/gp_eot_case1.txt`,
//! Jacobians against finite differences, the information form against the dense 2m-row formulas,
//! synthetic tracking accuracy, long random runs, degenerate frames, the track life cycle, the
//! tracks.csv round trip and the `filter` CLI end to end.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{DMatrix, DVector, Vector2};
use startrack::RobotModel;
use startrack::internals::track::model::{F0, PSI};
use startrack::internals::track::{IekfOptions, predict, update};
use startrack::{Estimate, Model};
use startrack::{GpMean, KernelDerivative, StopTest, TrackerConfig};

/// `key = numbers` lines and `key:` blocks of indented rows.
fn golden() -> HashMap<String, Vec<f64>> {
    let path = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/golden/gp_eot_case1.txt"
    ));
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut out: HashMap<String, Vec<f64>> = HashMap::new();
    let mut block: Option<String> = None;
    for line in text.lines() {
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        if line.starts_with(' ') {
            if let Some(key) = &block {
                let nums: Vec<f64> = line
                    .split_whitespace()
                    .map(|s| s.parse().unwrap())
                    .collect();
                out.get_mut(key).unwrap().extend(nums);
            }
            continue;
        }
        block = None;
        if let Some((key, values)) = line.split_once(" = ") {
            let nums: Result<Vec<f64>, _> = values.split_whitespace().map(str::parse).collect();
            if let Ok(nums) = nums {
                out.insert(key.trim().to_string(), nums);
            }
        } else if let Some(key) = line.strip_suffix(':') {
            let key = key.split(" rows").next().unwrap().trim().to_string();
            out.insert(key.clone(), Vec::new());
            block = Some(key);
        }
    }
    out
}

/// Model, prior estimate, points and the parsed golden file.
type GoldenCase = (
    Model,
    Estimate,
    Vec<Vector2<f64>>,
    HashMap<String, Vec<f64>>,
);

fn golden_config() -> TrackerConfig {
    TrackerConfig {
        gp_mean: GpMean::Zero,
        kernel_derivative: KernelDerivative::Exact,
        max_iterations: 10,
        tolerance: 1e-6,
        stop: StopTest::StepNorm,
        ..TrackerConfig::default()
    }
}

fn golden_case() -> GoldenCase {
    let g = golden();
    let model = Model::new(&golden_config(), &RobotModel::turtlebot4()).unwrap();
    let x = DVector::from_vec(g["x"].clone());
    let z = &g["Z (rows x y)"];
    let points: Vec<Vector2<f64>> = z.chunks(2).map(|c| Vector2::new(c[0], c[1])).collect();
    let mut p = DMatrix::zeros(16, 16);
    for (i, v) in [0.05f64, 0.05, 0.1, 0.2, 0.2, 0.1].iter().enumerate() {
        p[(i, i)] = v * v;
    }
    p.view_mut((F0, F0), (10, 10))
        .copy_from(model.gp().k_prior());
    (
        model,
        Estimate {
            stamp_s: 0.0,
            x,
            p,
            axis_fixed: false,
        },
        points,
        g,
    )
}

fn assert_close(what: &str, got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (a, b)) in got.iter().zip(want).enumerate() {
        assert!(
            (a - b).abs() <= tol,
            "{what}[{i}]: got {a:.15}, want {b:.15} (diff {:e})",
            a - b
        );
    }
}

#[test]
fn golden_measurement_model() {
    let (model, prior, points, g) = golden_case();
    let theta: Vec<f64> = points
        .iter()
        .map(|z| model.body_angle(&prior.x, z))
        .collect();
    assert_close("theta_body", &theta, &g["theta_body"], 1e-9);
    let r: Vec<f64> = theta
        .iter()
        .map(|&t| model.gp().radius(t, &prior.x.as_slice()[F0..]))
        .collect();
    assert_close("r(theta)", &r, &g["r(theta)"], 1e-9);
    let (h, jac, rb) = model.measurement_model(&prior.x, &points);
    assert_close("h", h.as_slice(), &g["h"], 1e-9);
    let mut h13 = Vec::new();
    let mut h7 = Vec::new();
    for row in 0..6 {
        for c in 0..3 {
            h13.push(jac[(row, c)]);
        }
        for c in 3..6 {
            assert_eq!(jac[(row, c)], 0.0);
        }
        for c in F0..16 {
            h7.push(jac[(row, c)]);
        }
    }
    assert_close("H(:,1:3)", &h13, &g["H(:,1:3)"], 1e-9);
    assert_close("H(:,7:end)", &h7, &g["H(:,7:end)"], 1e-9);
    let r_blocks: Vec<f64> = rb
        .iter()
        .flat_map(|m| [m[(0, 0)], m[(0, 1)], m[(1, 1)]])
        .collect();
    assert_close("R", &r_blocks, &g["R 2x2 blocks (r11 r12 r22)"], 1e-9);
}

fn sqrt_diag(p: &DMatrix<f64>) -> Vec<f64> {
    (0..p.nrows()).map(|i| p[(i, i)].sqrt()).collect()
}

#[test]
fn golden_ekf_step() {
    let (model, prior, points, g) = golden_case();
    let opts = IekfOptions {
        max_iterations: 1,
        tolerance: 1e-6,
        stop: StopTest::StepNorm,
    };
    let up = update(&prior, &points, &model, &opts).unwrap();
    assert_eq!(up.iterations, 1);
    assert_close(
        "EKF x",
        up.estimate.x.as_slice(),
        &g["EKF (1 iteration) posterior x"],
        1e-9,
    );
    assert_close(
        "EKF sqrt diag P",
        &sqrt_diag(&up.estimate.p),
        &g["EKF posterior sqrt(diag P)"],
        1e-9,
    );
}

#[test]
fn golden_iekf_posterior() {
    let (model, prior, points, g) = golden_case();
    let opts = IekfOptions {
        max_iterations: 10,
        tolerance: 1e-6,
        stop: StopTest::StepNorm,
    };
    let up = update(&prior, &points, &model, &opts).unwrap();
    assert_eq!(up.iterations, 4);
    assert!(up.converged);
    assert_close(
        "IEKF x",
        up.estimate.x.as_slice(),
        &g["IEKF (tol 1e-6, 4 iterations) posterior x"],
        1e-9,
    );
    assert_close(
        "IEKF sqrt diag P",
        &sqrt_diag(&up.estimate.p),
        &g["IEKF posterior sqrt(diag P)"],
        1e-9,
    );
}
fn paper_model(config: &TrackerConfig) -> Model {
    Model::new(config, &RobotModel::turtlebot4()).unwrap()
}

/// A state near a robot at (1.5, −0.4) with a wavy extent, and points around it.
fn jacobian_case(model: &Model) -> (DVector<f64>, Vec<Vector2<f64>>) {
    let n = model.gp().len();
    let mut x = DVector::zeros(6 + n);
    x[0] = 1.5;
    x[1] = -0.4;
    x[PSI] = 0.7;
    x[3] = 0.1;
    x[4] = 0.05;
    x[5] = -0.2;
    for i in 0..n {
        x[F0 + i] = 0.17 + 0.01 * (i as f64 * 1.3).sin();
    }
    let points = (0..9)
        .map(|j| {
            let a = 0.31 + j as f64 * 0.69;
            let r = 0.15 + 0.01 * j as f64;
            Vector2::new(1.5 + r * a.cos(), -0.4 + r * a.sin())
        })
        .collect();
    (x, points)
}

#[test]
fn jacobians_match_central_differences() {
    use startrack::PriorShape;
    let variants = [
        TrackerConfig {
            gp_mean: GpMean::Zero,
            ..TrackerConfig::default()
        },
        TrackerConfig::default(),
        TrackerConfig {
            prior_shape: PriorShape::Rectangle,
            prior_length_m: 0.4,
            prior_width_m: 0.3,
            ..TrackerConfig::default()
        },
        TrackerConfig {
            test_angles: 7,
            ..TrackerConfig::default()
        },
    ];
    for config in variants {
        let model = paper_model(&config);
        let (x, points) = jacobian_case(&model);
        let (_, jac, _) = model.measurement_model(&x, &points);
        let eps = 1e-6;
        for col in 0..x.len() {
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[col] += eps;
            xm[col] -= eps;
            let (hp, _, _) = model.measurement_model(&xp, &points);
            let (hm, _, _) = model.measurement_model(&xm, &points);
            for row in 0..hp.len() {
                let fd = (hp[row] - hm[row]) / (2.0 * eps);
                assert!(
                    (jac[(row, col)] - fd).abs() < 1e-7,
                    "{:?} {:?} H[{row},{col}] = {} vs {fd}",
                    config.gp_mean,
                    config.prior_shape,
                    jac[(row, col)]
                );
            }
        }
    }
    // The reference derivative is not the exact one (it keeps σ_r²): it must differ in ∂h/∂ψ.
    let exact = paper_model(&TrackerConfig::default());
    let reference = paper_model(&TrackerConfig {
        kernel_derivative: KernelDerivative::Reference,
        ..TrackerConfig::default()
    });
    let (x, points) = jacobian_case(&exact);
    let (_, je, _) = exact.measurement_model(&x, &points);
    let (_, jr, _) = reference.measurement_model(&x, &points);
    assert!((je.column(PSI) - jr.column(PSI)).amax() > 1e-5);
}

/// The dense Q: [[T³/3, T²/2], [T²/2, T]] ⊗ diag(σ²) on the kinematics, (1 − a²) K on the extent.
fn process_noise(model: &Model, n: usize, t: f64, a: f64, sigma: [f64; 3]) -> DMatrix<f64> {
    let mut q = DMatrix::zeros(n, n);
    for (d, s) in sigma.iter().enumerate() {
        let s2 = s * s;
        q[(d, d)] = t.powi(3) / 3.0 * s2;
        q[(d, d + 3)] = t * t / 2.0 * s2;
        q[(d + 3, d)] = t * t / 2.0 * s2;
        q[(d + 3, d + 3)] = t * s2;
    }
    q.view_mut((F0, F0), (n - F0, n - F0))
        .copy_from(&(model.gp().k_prior() * (1.0 - a * a)));
    q
}

#[test]
fn predict_matches_the_dense_formula() {
    let config = TrackerConfig::default();
    let model = paper_model(&config);
    let (x, _) = jacobian_case(&model);
    let n = x.len();
    let mut rng_p = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) as f64).sin() * 0.01);
    rng_p = &rng_p * rng_p.transpose() + DMatrix::identity(n, n) * 1e-4;
    let est = Estimate {
        stamp_s: 1.0,
        x: x.clone(),
        p: rng_p.clone(),
        axis_fixed: false,
    };
    let t = 0.37;
    let out = predict(&est, t, &model).unwrap();
    let a = (-config.forgetting_per_s * t).exp();
    let mut f = DMatrix::identity(n, n);
    for d in 0..3 {
        f[(d, d + 3)] = t;
    }
    for i in F0..n {
        f[(i, i)] = a;
    }
    let q = process_noise(&model, n, t, a, [0.05, 0.05, 0.01]);
    let want_p = &f * &rng_p * f.transpose() + q;
    assert!((out.p - want_p).amax() < 1e-15);
    let m = model.gp().mean_theta();
    for i in 0..10 {
        let want = m[i] + a * (x[F0 + i] - m[i]);
        assert!((out.x[F0 + i] - want).abs() < 1e-15);
    }
    assert!((out.x[0] - (1.5 + t * 0.1)).abs() < 1e-15);
    assert!((out.x[PSI] - (0.7 - t * 0.2)).abs() < 1e-15);
    assert_eq!(out.stamp_s, 1.37);
    // T = 0 changes nothing; T < 0 and NaN are errors.
    let same = predict(&est, 0.0, &model).unwrap();
    assert!((same.p - &est.p).amax() < 1e-18 && same.x == est.x);
    assert!(predict(&est, -0.1, &model).is_err());
    assert!(predict(&est, f64::NAN, &model).is_err());
}

/// The textbook IEKF with the dense 2m×2m S (the oracle of the information form).
fn dense_iekf(
    model: &Model,
    prior: &Estimate,
    points: &[Vector2<f64>],
    iters: usize,
    tol: f64,
) -> (DVector<f64>, DMatrix<f64>, usize) {
    dense_iekf_with_noise(model, prior, points, &[], iters, tol)
}

/// [`dense_iekf`] with each point's sensor covariance added to its R block.
fn dense_iekf_with_noise(
    model: &Model,
    prior: &Estimate,
    points: &[Vector2<f64>],
    noise: &[nalgebra::Matrix2<f64>],
    iters: usize,
    tol: f64,
) -> (DVector<f64>, DMatrix<f64>, usize) {
    let z = DVector::from_iterator(2 * points.len(), points.iter().flat_map(|p| [p.x, p.y]));
    let dense_r = |blocks: &[nalgebra::Matrix2<f64>]| {
        let mut r = DMatrix::zeros(2 * blocks.len(), 2 * blocks.len());
        for (j, b) in blocks.iter().enumerate() {
            r.view_mut((2 * j, 2 * j), (2, 2)).copy_from(b);
        }
        r
    };
    let gain = |x: &DVector<f64>| {
        let (h, jac, mut rb) = model.measurement_model(x, points);
        for (b, n) in rb.iter_mut().zip(noise) {
            *b += n;
        }
        let r = dense_r(&rb);
        let s = &jac * &prior.p * jac.transpose() + &r;
        let k = &prior.p * jac.transpose() * s.try_inverse().unwrap();
        (h, jac, r, k)
    };
    let mut xi = prior.x.clone();
    let mut last = gain(&xi);
    let mut it = 0;
    let mut converged = false;
    while it < iters {
        let (h, jac, _, k) = &last;
        let mut d = &prior.x - &xi;
        d[PSI] = startrack::internals::geometry::wrap_angle(d[PSI]);
        let next = &prior.x + k * (&z - h - jac * d);
        let step = (&next - &xi).norm();
        xi = next;
        it += 1;
        if step < tol || it == iters {
            converged = step < tol;
            break;
        }
        last = gain(&xi);
    }
    if converged && iters > 1 {
        last = gain(&xi);
    }
    let (_, jac, r, k) = last;
    let n = xi.len();
    let a = DMatrix::identity(n, n) - &k * &jac;
    let p = &a * &prior.p * a.transpose() + &k * r * k.transpose();
    (xi, p, it)
}

fn half_circle_points(
    c: Vector2<f64>,
    r: f64,
    m: usize,
    noise: &mut dyn FnMut() -> f64,
) -> Vec<Vector2<f64>> {
    let towards = (-c).y.atan2(-c.x);
    (0..m)
        .map(|j| {
            let a = towards - std::f64::consts::FRAC_PI_2
                + std::f64::consts::PI * (j as f64 + 0.5) / m as f64;
            Vector2::new(c.x + r * a.cos() + noise(), c.y + r * a.sin() + noise())
        })
        .collect()
}

#[test]
fn information_form_matches_the_dense_iekf() {
    for (config, iters) in [
        (TrackerConfig::default(), 10),
        (startrack::TrackerPreset::Reference.config(), 1),
    ] {
        let model = paper_model(&config);
        let truth = Vector2::new(2.1, 0.6);
        let mut k = 0u32;
        let mut noise = || {
            k += 1;
            0.02 * ((k as f64) * 12.9898).sin()
        };
        let points = half_circle_points(truth, 0.17, 25, &mut noise);
        let init = model.initial_estimate(0.0, &points, &config).unwrap();
        let mut prior = predict(&init, 0.1, &model).unwrap();
        prior.x[0] += 0.03;
        prior.x[PSI] = 3.1;
        let opts = IekfOptions {
            max_iterations: iters,
            tolerance: 1e-9,
            stop: StopTest::StepNorm,
        };
        let up = update(&prior, &points, &model, &opts).unwrap();
        let (x, p, it) = dense_iekf(&model, &prior, &points, iters, 1e-9);
        assert_eq!(up.iterations, it);
        let mut dx = &up.estimate.x - &x;
        dx[PSI] = startrack::internals::geometry::wrap_angle(dx[PSI]);
        assert!(dx.amax() < 1e-9, "{dx}");
        let rel = (&up.estimate.p - &p).amax() / p.amax();
        assert!(rel < 1e-9, "{rel}");
    }
}

#[test]
fn per_point_noise_in_the_information_form_matches_the_dense_iekf() {
    use startrack::internals::track::update_with_noise;
    let config = TrackerConfig {
        sigma_m_m: 0.01,
        ..TrackerConfig::default()
    };
    let model = paper_model(&config);
    let truth = Vector2::new(2.1, 0.6);
    let mut k = 0u32;
    let mut noise = || {
        k += 1;
        0.005 * ((k as f64) * 12.9898).sin()
    };
    let points = half_circle_points(truth, 0.17, 25, &mut noise);
    // Anisotropic covariances along each point's sensor ray, of different sizes.
    let blocks: Vec<nalgebra::Matrix2<f64>> = points
        .iter()
        .enumerate()
        .map(|(j, p)| {
            let u = p.normalize();
            let v = Vector2::new(-u.y, u.x);
            let along = (0.002 + 0.0004 * j as f64).powi(2);
            u * u.transpose() * along + v * v.transpose() * 1e-6
        })
        .collect();
    for iters in [1, 10] {
        let init = model.initial_estimate(0.0, &points, &config).unwrap();
        let mut prior = predict(&init, 0.1, &model).unwrap();
        prior.x[0] += 0.02;
        let opts = IekfOptions {
            max_iterations: iters,
            tolerance: 1e-9,
            stop: StopTest::StepNorm,
        };
        let up = update_with_noise(&prior, &points, &blocks, &model, &opts).unwrap();
        let (x, p, it) = dense_iekf_with_noise(&model, &prior, &points, &blocks, iters, 1e-9);
        assert_eq!(up.iterations, it);
        let mut dx = &up.estimate.x - &x;
        dx[PSI] = startrack::internals::geometry::wrap_angle(dx[PSI]);
        assert!(dx.amax() < 1e-9, "{dx}");
        let rel = (&up.estimate.p - &p).amax() / p.amax();
        assert!(rel < 1e-9, "{rel}");
        // The sensor term matters: without it the position variance is smaller (by 4 %: along
        // the view the centre is held by the extent prior more than by the points).
        let plain = update(&prior, &points, &model, &opts).unwrap();
        let (with, without) = (p[(0, 0)], plain.estimate.p[(0, 0)]);
        assert!(with > 1.02 * without, "{with} vs {without}");
    }
}

#[test]
fn coordinated_turn_predict_is_f_p_ft_plus_q() {
    let config = TrackerConfig {
        motion: startrack::Motion::CoordinatedTurn,
        sigma_psi: 0.8,
        ..TrackerConfig::default()
    };
    let model = paper_model(&config);
    let (mut x, _) = jacobian_case(&model);
    x[3] = 0.15;
    x[4] = -0.1;
    x[5] = 0.6;
    let n = x.len();
    let mut p0 = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) as f64).sin() * 0.01);
    p0 = &p0 * p0.transpose() + DMatrix::identity(n, n) * 1e-4;
    let est = Estimate {
        stamp_s: 0.0,
        x: x.clone(),
        p: p0.clone(),
        axis_fixed: false,
    };
    let t = 0.23;
    let out = predict(&est, t, &model).unwrap();
    // F by central differences of the mean prediction (P = 0 there), Q as the CV model's.
    let mean = |x: &DVector<f64>| {
        let e = Estimate {
            stamp_s: 0.0,
            x: x.clone(),
            p: DMatrix::identity(n, n),
            axis_fixed: false,
        };
        predict(&e, t, &model).unwrap().x
    };
    let mut f = DMatrix::zeros(n, n);
    for k in 0..n {
        let h = 1e-6;
        let (mut up, mut dn) = (x.clone(), x.clone());
        up[k] += h;
        dn[k] -= h;
        f.set_column(k, &((mean(&up) - mean(&dn)) / (2.0 * h)));
    }
    let a = (-config.forgetting_per_s * t).exp();
    let q = process_noise(&model, n, t, a, [0.05, 0.05, 0.8]);
    let want = &f * &p0 * f.transpose() + q;
    assert!(
        (&out.p - &want).amax() < 1e-9,
        "{}",
        (&out.p - &want).amax()
    );
    // The velocity turned by ωT.
    let turned = 0.6 * t;
    let want_vx = 0.15 * turned.cos() + 0.1 * turned.sin();
    assert!((out.x[3] - want_vx).abs() < 1e-12);
}

#[test]
fn mahalanobis_stop_converges() {
    let (model, prior, points, g) = golden_case();
    let opts = IekfOptions {
        max_iterations: 10,
        tolerance: 1e-10,
        stop: StopTest::Mahalanobis,
    };
    let up = update(&prior, &points, &model, &opts).unwrap();
    assert!(
        up.converged && up.iterations >= 2 && up.iterations < 10,
        "{}",
        up.iterations
    );
    assert_close(
        "IEKF x",
        up.estimate.x.as_slice(),
        &g["IEKF (tol 1e-6, 4 iterations) posterior x"],
        1e-8,
    );
}

fn gaussian(rng: &mut rand_chacha::ChaCha8Rng) -> f64 {
    use rand::RngExt;
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[test]
fn paper_variant_tracks_a_moving_circle() {
    use rand::SeedableRng;
    use startrack::{TrackStatus, Tracker};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let config = TrackerConfig::default();
    let mut tracker = Tracker::new(&config, &RobotModel::turtlebot4()).unwrap();
    let (start, vel) = (Vector2::new(2.0, -1.0), Vector2::new(0.0, 0.2));
    let (mut se, mut count, mut radius_sum, mut speed_err) = (0.0, 0usize, 0.0, 0.0f64);
    for frame in 0..200 {
        let t = frame as f64 * 0.1;
        let c = start + vel * t;
        let points = half_circle_points(c, 0.17, 30, &mut || 0.02 * gaussian(&mut rng));
        let out = tracker.step(frame, t, Some(&points)).unwrap();
        assert_eq!(out.status, TrackStatus::Tracking);
        let e = out.estimate.unwrap();
        if t >= 5.0 {
            se += (e.position() - c).norm_squared();
            radius_sum += e.radii().iter().sum::<f64>() / e.radii().len() as f64;
            speed_err = speed_err.max((e.velocity() - vel).norm());
            count += 1;
        }
    }
    let rmse = (se / count as f64).sqrt();
    let mean_r = radius_sum / count as f64;
    eprintln!(
        "moving circle: position RMSE {rmse:.5} m, mean radius {mean_r:.5} m, max velocity error {speed_err:.4} m/s"
    );
    assert!(rmse <= 0.01, "position RMSE {rmse}");
    assert!((mean_r - 0.17).abs() <= 0.005, "mean radius {mean_r}");
    assert!(speed_err < 0.1, "velocity error {speed_err}");
}

fn assert_spd(p: &DMatrix<f64>, what: &str) {
    assert!(p.iter().all(|v| v.is_finite()), "{what}: not finite");
    let asym = (p - p.transpose()).amax();
    assert!(
        asym <= 1e-12 * p.amax().max(1e-300),
        "{what}: asymmetric by {asym}"
    );
    assert!(
        p.clone().cholesky().is_some(),
        "{what}: not positive definite"
    );
}

#[test]
fn long_random_runs_keep_p_symmetric_positive_definite() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for (run, config) in [
        TrackerConfig::default(),
        startrack::TrackerPreset::Reference.config(),
    ]
    .into_iter()
    .enumerate()
    {
        let model = paper_model(&config);
        let opts = IekfOptions {
            max_iterations: config.max_iterations,
            tolerance: config.tolerance,
            stop: config.stop,
        };
        let mut c = Vector2::new(2.0, 0.0);
        let first = half_circle_points(c, 0.17, 30, &mut || 0.0);
        let mut est = model.initial_estimate(0.0, &first, &config).unwrap();
        let steps = 50_000;
        for step in 0..steps {
            let dt: f64 = if rng.random::<f64>() < 0.1 {
                0.0
            } else {
                rng.random::<f64>() * 0.5
            };
            let heading: f64 = rng.random::<f64>() * std::f64::consts::TAU;
            c += Vector2::new(heading.cos(), heading.sin()) * 0.3 * dt;
            if c.norm() > 3.5 || c.norm() < 0.8 {
                c = Vector2::new(2.0, 0.0);
            }
            est = predict(&est, dt, &model).unwrap();
            assert_spd(&est.p, &format!("run {run} step {step} predict"));
            let m = rng.random_range(0..=60usize);
            let points = half_circle_points(c, 0.17, m, &mut || 0.02 * gaussian(&mut rng));
            est = update(&est, &points, &model, &opts).unwrap().estimate;
            assert_spd(&est.p, &format!("run {run} step {step} update"));
            assert!(est.x.iter().all(|v| v.is_finite()));
            if est.pos_std_m() > 0.5 || (est.position() - c).norm() > 1.0 {
                // A real tracker would end this track; start again, as it would.
                est = model
                    .initial_estimate(est.stamp_s, &first, &config)
                    .unwrap();
            }
        }
    }
}

#[test]
fn degenerate_frames_neither_panic_nor_give_nan() {
    use startrack::{TrackStatus, Tracker};
    for config in [
        TrackerConfig::default(),
        startrack::TrackerPreset::Reference.config(),
    ] {
        let mut tracker = Tracker::new(&config, &RobotModel::turtlebot4()).unwrap();
        let c = Vector2::new(1.8, 0.4);
        let good = half_circle_points(c, 0.17, 30, &mut || 0.0);
        let mut frame = 0;
        let mut step = |tracker: &mut Tracker, stamp: f64, pts: Option<&[Vector2<f64>]>| {
            let out = tracker.step(frame, stamp, pts).unwrap();
            frame += 1;
            if let Some(e) = &out.estimate {
                assert!(e.is_finite(), "frame {}", out.frame);
                assert_spd(&e.p, "degenerate");
            }
            assert!(out.heading_rad.is_none_or(f64::is_finite));
            out
        };
        // Degenerate frames before any track: 1 point, 2 points, a point at the origin.
        let out = step(&mut tracker, 0.0, Some(&[Vector2::new(1.0, 1.0)]));
        assert_eq!(out.status, TrackStatus::Tracking);
        step(
            &mut tracker,
            0.0,
            Some(&[Vector2::new(1.0, 1.0), Vector2::new(1.1, 1.0)]),
        );
        step(&mut tracker, 0.1, Some(&[]));
        step(&mut tracker, 0.2, None);
        step(&mut tracker, 0.3, Some(&good));
        // Points exactly at the estimated centre, and repeated stamps.
        let centre = tracker.estimate().unwrap().position();
        step(&mut tracker, 0.3, Some(&[centre, centre, centre]));
        step(&mut tracker, 0.3, Some(&[centre]));
        step(&mut tracker, 0.3, Some(&good));
        step(&mut tracker, 0.3, Some(&good));
        // Non-finite points are skipped and counted.
        let out = step(
            &mut tracker,
            0.4,
            Some(&[Vector2::new(f64::NAN, 1.0), good[0]]),
        );
        assert_eq!(out.points_skipped, 1);
        // Absurd points make the filter fail: the failure is a value, the track restarts, no NaN.
        let out = step(
            &mut tracker,
            0.5,
            Some(&[Vector2::new(1e308, 1e308), Vector2::new(-1e308, 1e308)]),
        );
        assert!(out.estimate.as_ref().is_none_or(|e| e.is_finite()));
        let out = step(&mut tracker, 0.6, Some(&good));
        assert_eq!(out.status, TrackStatus::Tracking);
    }
}

#[test]
fn time_going_backwards_is_an_error_naming_the_frame() {
    use startrack::{TrackError, Tracker};
    let mut tracker = Tracker::new(&TrackerConfig::default(), &RobotModel::turtlebot4()).unwrap();
    let pts = half_circle_points(Vector2::new(2.0, 0.0), 0.17, 20, &mut || 0.0);
    tracker.step(41, 4.1, Some(&pts)).unwrap();
    tracker.step(42, 4.1, Some(&pts)).unwrap();
    let err = tracker.step(43, 4.0, Some(&pts)).unwrap_err();
    assert!(matches!(
        err,
        TrackError::TimeWentBackwards { frame: 43, .. }
    ));
    assert!(err.to_string().contains("frame 43"), "{err}");
    let err = tracker.step(44, f64::NAN, None).unwrap_err();
    assert!(err.to_string().contains("frame 44"), "{err}");
}

#[test]
fn track_life_cycle_start_coast_end_restart() {
    use startrack::{TrackStatus, Tracker};
    let config = TrackerConfig::default();
    let mut tracker = Tracker::new(&config, &RobotModel::turtlebot4()).unwrap();
    let pts = half_circle_points(Vector2::new(2.0, 0.0), 0.17, 20, &mut || 0.0);
    let out = tracker.step(0, 0.0, None).unwrap();
    assert_eq!(out.status, TrackStatus::None);
    assert!(out.estimate.is_none() && out.heading_rad.is_none());
    let out = tracker.step(1, 0.1, Some(&pts)).unwrap();
    assert_eq!(out.status, TrackStatus::Tracking);
    assert!(out.started && out.iterations >= 1);
    // The one-sided correction puts the start near the true centre, not the centroid.
    assert!((out.estimate.unwrap().position() - Vector2::new(2.0, 0.0)).norm() < 0.03);
    let out = tracker.step(2, 0.2, Some(&pts)).unwrap();
    assert!(!out.started && out.status == TrackStatus::Tracking);
    let mut stamp = 0.2;
    let mut frame = 3;
    // Coast until 2 s without detections have passed.
    loop {
        stamp += 0.3;
        let out = tracker.step(frame, stamp, None).unwrap();
        frame += 1;
        if stamp - 0.2 < config.max_coast_s {
            assert_eq!(out.status, TrackStatus::Coasting, "at {stamp}");
            assert_eq!(out.iterations, 0);
        } else {
            assert_eq!(out.status, TrackStatus::None, "at {stamp}");
            break;
        }
    }
    let out = tracker.step(frame, stamp + 0.1, Some(&pts)).unwrap();
    assert!(out.started && out.status == TrackStatus::Tracking);
    // A gap longer than the timeout with a detection at its end: a new track.
    let out = tracker.step(frame + 1, stamp + 5.0, Some(&pts)).unwrap();
    assert!(out.started);
    // Position std beyond the bound ends a coasting track.
    let tight = TrackerConfig {
        max_position_std_m: 0.06,
        ..TrackerConfig::default()
    };
    let mut tracker = Tracker::new(&tight, &RobotModel::turtlebot4()).unwrap();
    tracker.step(0, 0.0, Some(&pts)).unwrap();
    let mut ended = false;
    for k in 1..20 {
        let out = tracker.step(k, k as f64 * 0.1, None).unwrap();
        if out.status == TrackStatus::None {
            ended = true;
            break;
        }
        assert!(out.estimate.unwrap().pos_std_m() <= 0.06);
    }
    assert!(ended, "position std never passed the bound");
}

#[test]
fn heading_comes_from_the_velocity_when_moving() {
    use startrack::Tracker;
    let mut tracker = Tracker::new(&TrackerConfig::default(), &RobotModel::turtlebot4()).unwrap();
    let mut last = None;
    for k in 0..60 {
        let t = k as f64 * 0.1;
        let c = Vector2::new(2.0 - 0.2 * t, 0.5);
        let pts = half_circle_points(c, 0.17, 30, &mut || 0.0);
        last = Some(tracker.step(k, t, Some(&pts)).unwrap());
    }
    let out = last.unwrap();
    let h = out.heading_rad.unwrap();
    assert!(
        (startrack::internals::geometry::wrap_angle(h - std::f64::consts::PI)).abs() < 0.1,
        "{h}"
    );
    // Standing still: heading = ψ.
    let mut tracker = Tracker::new(&TrackerConfig::default(), &RobotModel::turtlebot4()).unwrap();
    let pts = half_circle_points(Vector2::new(2.0, 0.0), 0.17, 30, &mut || 0.0);
    let out = tracker.step(0, 0.0, Some(&pts)).unwrap();
    assert_eq!(out.heading_rad.unwrap(), out.estimate.unwrap().psi());
}

#[test]
fn tracks_csv_round_trip() {
    use startrack::runfiles::read_tracks;
    use startrack::runfiles::{TracksWriter, tracks_header};
    use startrack::{TrackStatus, Tracker};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tracks.csv");
    let mut tracker = Tracker::new(&TrackerConfig::default(), &RobotModel::turtlebot4()).unwrap();
    let pts = half_circle_points(Vector2::new(2.0, 0.3), 0.17, 20, &mut || 0.0);
    let mut outputs = Vec::new();
    {
        let mut w = TracksWriter::create(&path, 10).unwrap();
        for (k, p) in [None, Some(&pts[..]), Some(&pts[..]), None]
            .into_iter()
            .enumerate()
        {
            let out = tracker.step(k, k as f64 * 0.1, p).unwrap();
            w.write(&out).unwrap();
            outputs.push(out);
        }
        w.flush().unwrap();
    }
    let text = std::fs::read_to_string(&path).unwrap();
    let header = text.lines().next().unwrap();
    assert_eq!(header, tracks_header(10).join(","));
    assert!(header.starts_with("frame,stamp_s,status,x_m,y_m,heading_rad,psi_rad,vx_mps,vy_mps,yaw_rate_rps,pxx_m2,pxy_m2,pyy_m2,pos_std_m,r0_m,"));
    // The radii, then the track's id (empty: the single-track filter numbers no tracks).
    assert!(header.ends_with(",r9_m,track_id"));
    assert_eq!(
        text.lines().nth(1).unwrap(),
        format!("0,0,none{}", ",".repeat(22))
    );
    let rows = read_tracks(&path).unwrap();
    assert_eq!(rows.len(), 4);
    assert_eq!(rows[0].status, TrackStatus::None);
    assert!(rows[0].x_m.is_none() && rows[0].radii_m.is_empty());
    assert_eq!(rows[3].status, TrackStatus::Coasting);
    for (row, out) in rows.iter().zip(&outputs).skip(1) {
        let e = out.estimate.as_ref().unwrap();
        let s = row;
        assert_eq!(row.frame, out.frame);
        assert_eq!(row.stamp_s, out.stamp_s);
        assert_eq!(
            (s.x_m, s.y_m, s.psi_rad),
            (Some(e.x[0]), Some(e.x[1]), Some(e.psi()))
        );
        assert_eq!(s.heading_rad, out.heading_rad);
        assert_eq!(
            (s.pxx_m2, s.pxy_m2, s.pyy_m2),
            (Some(e.p[(0, 0)]), Some(e.p[(0, 1)]), Some(e.p[(1, 1)]))
        );
        assert_eq!(s.pos_std_m, Some(e.pos_std_m()));
        assert_eq!(s.radii_m, e.radii().to_vec());
        assert_eq!(s.track_id, None);
    }
}

#[test]
fn filter_cli_end_to_end() {
    use std::fmt::Write;
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("measurements.csv");
    let mut text = String::from("frame,stamp_s,x_m,y_m\n");
    // 40 frames at 10 Hz of a circle moving along +x; frames 10..=14 have no rows (no detection).
    for frame in 0..40 {
        if (10..15).contains(&frame) {
            continue;
        }
        let t = frame as f64 * 0.1;
        let c = Vector2::new(1.5 + 0.2 * t, 0.3);
        for p in half_circle_points(c, 0.17, 25, &mut || 0.0) {
            writeln!(text, "{frame},{t},{},{}", p.x, p.y).unwrap();
        }
    }
    std::fs::write(&input, text).unwrap();
    for preset in ["paper", "reference"] {
        let out_dir = dir.path().join(preset);
        let status = std::process::Command::new(env!("CARGO_BIN_EXE_startrack"))
            .args([
                "filter",
                input.to_str().unwrap(),
                "--out",
                out_dir.to_str().unwrap(),
                "--preset",
                preset,
            ])
            .status()
            .unwrap();
        assert!(status.success());
        let rows = startrack::runfiles::read_tracks(&out_dir.join("tracks.csv")).unwrap();
        assert_eq!(rows.len(), 40);
        assert!(rows.iter().enumerate().all(|(i, r)| r.frame == i));
        use startrack::TrackStatus;
        assert!(
            rows[10..15]
                .iter()
                .all(|r| r.status == TrackStatus::Coasting)
        );
        assert!((rows[12].stamp_s - 1.2).abs() < 1e-12);
        let last = &rows[39];
        let truth = Vector2::new(1.5 + 0.2 * 3.9, 0.3);
        assert!(
            (Vector2::new(last.x_m.unwrap(), last.y_m.unwrap()) - truth).norm() < 0.03,
            "{preset}: {last:?}"
        );
    }
    // A config file overrides the preset; a misspelt key is an error naming it.
    let cfg = dir.path().join("c.toml");
    std::fs::write(&cfg, "[tracker]\ntest_angles = 12\n").unwrap();
    let out_dir = dir.path().join("n12");
    let ok = std::process::Command::new(env!("CARGO_BIN_EXE_startrack"))
        .args([
            "filter",
            input.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
            "--config",
            cfg.to_str().unwrap(),
        ])
        .status()
        .unwrap();
    assert!(ok.success());
    let header = std::fs::read_to_string(out_dir.join("tracks.csv")).unwrap();
    // The radii, then the track's id (docs/design.md, "Files the tool writes").
    assert!(header.lines().next().unwrap().ends_with(",r11_m,track_id"));
    std::fs::write(&cfg, "[tracker]\ntest_angels = 12\n").unwrap();
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_startrack"))
        .args([
            "filter",
            input.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
            "--config",
            cfg.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("test_angels"));
    // A malformed line is an error naming the file and line.
    std::fs::write(&input, "frame,stamp_s,x_m,y_m\n0,0,1,2\n1,0.1,oops,2\n").unwrap();
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_startrack"))
        .args([
            "filter",
            input.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && err.contains("measurements.csv") && err.contains("line 3"),
        "{err}"
    );
}
