//! Integration tests of the GP-EOT tracker: the golden vectors of `../shared/golden/gp_eot_case1.txt`,
//! Jacobians against finite differences, the information form against the dense 2m-row formulas,
//! synthetic tracking accuracy, long random runs, degenerate frames, the track life cycle, the
//! tracks.csv round trip and the `filter` CLI end to end.

use std::collections::HashMap;
use std::path::PathBuf;

use nalgebra::{DMatrix, DVector, Vector2};
use startrack::track::model::{F0, PSI};
use startrack::track::{
    Estimate, GpMean, IekfOptions, KernelDerivative, Model, StopTest, TrackerConfig, predict,
    update,
};
use startrack::RobotModel;

/// The shared directory: `STARTRACK_SHARED`, else `../shared` beside the crate, else `/work/shared`.
fn shared_dir() -> PathBuf {
    if let Ok(dir) = std::env::var("STARTRACK_SHARED") {
        return PathBuf::from(dir);
    }
    let beside = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared");
    if beside.is_dir() {
        return beside;
    }
    PathBuf::from("/work/shared")
}

/// `key = numbers` lines and `key:` blocks of indented rows.
fn golden() -> HashMap<String, Vec<f64>> {
    let path = shared_dir().join("golden/gp_eot_case1.txt");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut out: HashMap<String, Vec<f64>> = HashMap::new();
    let mut block: Option<String> = None;
    for line in text.lines() {
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        if line.starts_with(' ') {
            if let Some(key) = &block {
                let nums: Vec<f64> = line.split_whitespace().map(|s| s.parse().unwrap()).collect();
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

fn golden_case() -> (Model, Estimate, Vec<Vector2<f64>>, HashMap<String, Vec<f64>>) {
    let g = golden();
    let model = Model::new(&golden_config(), &RobotModel::turtlebot4()).unwrap();
    let x = DVector::from_vec(g["x"].clone());
    let z = &g["Z (rows x y)"];
    let points: Vec<Vector2<f64>> = z.chunks(2).map(|c| Vector2::new(c[0], c[1])).collect();
    let mut p = DMatrix::zeros(16, 16);
    for (i, v) in [0.05f64, 0.05, 0.1, 0.2, 0.2, 0.1].iter().enumerate() {
        p[(i, i)] = v * v;
    }
    p.view_mut((F0, F0), (10, 10)).copy_from(model.gp().k_prior());
    (model, Estimate { stamp_s: 0.0, x, p }, points, g)
}

fn assert_close(what: &str, got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (a, b)) in got.iter().zip(want).enumerate() {
        assert!((a - b).abs() <= tol, "{what}[{i}]: got {a:.15}, want {b:.15} (diff {:e})", a - b);
    }
}

#[test]
fn golden_measurement_model() {
    let (model, prior, points, g) = golden_case();
    let theta: Vec<f64> = points.iter().map(|z| model.body_angle(&prior.x, z)).collect();
    assert_close("theta_body", &theta, &g["theta_body"], 1e-9);
    let r: Vec<f64> = theta.iter().map(|&t| model.gp().radius(t, &prior.x.as_slice()[F0..])).collect();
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
    let r_blocks: Vec<f64> = rb.iter().flat_map(|m| [m[(0, 0)], m[(0, 1)], m[(1, 1)]]).collect();
    assert_close("R", &r_blocks, &g["R 2x2 blocks (r11 r12 r22)"], 1e-9);
}

fn sqrt_diag(p: &DMatrix<f64>) -> Vec<f64> {
    (0..p.nrows()).map(|i| p[(i, i)].sqrt()).collect()
}

#[test]
fn golden_ekf_step() {
    let (model, prior, points, g) = golden_case();
    let opts = IekfOptions { max_iterations: 1, tolerance: 1e-6, stop: StopTest::StepNorm };
    let up = update(&prior, &points, &model, &opts).unwrap();
    assert_eq!(up.iterations, 1);
    assert_close("EKF x", up.estimate.x.as_slice(), &g["EKF (1 iteration) posterior x"], 1e-9);
    assert_close("EKF sqrt diag P", &sqrt_diag(&up.estimate.p), &g["EKF posterior sqrt(diag P)"], 1e-9);
}

#[test]
fn golden_iekf_posterior() {
    let (model, prior, points, g) = golden_case();
    let opts = IekfOptions { max_iterations: 10, tolerance: 1e-6, stop: StopTest::StepNorm };
    let up = update(&prior, &points, &model, &opts).unwrap();
    assert_eq!(up.iterations, 4);
    assert!(up.converged);
    assert_close("IEKF x", up.estimate.x.as_slice(), &g["IEKF (tol 1e-6, 4 iterations) posterior x"], 1e-9);
    assert_close("IEKF sqrt diag P", &sqrt_diag(&up.estimate.p), &g["IEKF posterior sqrt(diag P)"], 1e-9);
}
#[test]
fn tmp_print_diff() {
    let (model, prior, points, g) = golden_case();
    let opts = IekfOptions { max_iterations: 10, tolerance: 1e-6, stop: StopTest::StepNorm };
    let up = update(&prior, &points, &model, &opts).unwrap();
    let s = sqrt_diag(&up.estimate.p);
    let m = s.iter().zip(&g["IEKF posterior sqrt(diag P)"]).map(|(a,b)| (a-b).abs()).fold(0.0, f64::max);
    let mx = up.estimate.x.iter().zip(&g["IEKF (tol 1e-6, 4 iterations) posterior x"]).map(|(a,b)| (a-b).abs()).fold(0.0, f64::max);
    eprintln!("MAXDIFF P {m:e} x {mx:e}");
}
