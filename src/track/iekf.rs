//! The iterated EKF measurement update in information form (`docs/tracker.md`, "Iterated EKF in
//! information form"; Baerveldt et al. 2023).
//!
//! Takes the predicted estimate and one frame's contour points; gives the posterior. Each
//! Gauss–Newton iterate xⁱ linearises every point, and the 2×2 blocks R_j⁻¹ are applied one point at
//! a time into G = Σ H_jᵀ R_j⁻¹ H_j and b = Σ H_jᵀ R_j⁻¹ e_j, e_j = z_j − h_j(xⁱ) − H_j (x⁻ − xⁱ); then
//! xⁱ⁺¹ = x⁻ + Λ⁻¹ b with Λ = (P⁻)⁻¹ + G, which equals x⁻ + K [z − h(xⁱ) − H (x⁻ − xⁱ)] because
//! K = P⁻Hᵀ(HP⁻Hᵀ + R)⁻¹ = Λ⁻¹HᵀR⁻¹. No 2m×2m matrix is formed.
//!
//! Covariance: the Joseph form P⁺ = (I − KH) P⁻ (I − KH)ᵀ + K R Kᵀ equals Λ⁻¹ for the gain
//! K = Λ⁻¹HᵀR⁻¹ (= P⁻Hᵀ S⁻¹), so it is computed as Λ⁻¹ from Λ's Cholesky factor, never forming S:
//! I − KH = Λ⁻¹(Λ − HᵀR⁻¹H) = Λ⁻¹(P⁻)⁻¹, hence (I − KH) P⁻ (I − KH)ᵀ = Λ⁻¹(P⁻)⁻¹Λ⁻¹ and
//! K R Kᵀ = Λ⁻¹HᵀR⁻¹ R R⁻¹HΛ⁻¹ = Λ⁻¹GΛ⁻¹; their sum is Λ⁻¹((P⁻)⁻¹ + G)Λ⁻¹ = Λ⁻¹. Like the Joseph
//! form, L⁻ᵀL⁻¹ is symmetric positive definite by construction. The tests check it against the dense
//! Joseph form with the 2m×2m S, and against the golden P.
//!
//! Where H, R, K are evaluated: when the stop test passes, at the final iterate (re-linearised there);
//! when the iteration budget runs out first — always for a one-step EKF — at the iterate the last step
//! was computed from, i.e. the Joseph form of the gain actually applied (for the EKF: at x⁻, the
//! textbook EKF covariance). Both golden vectors of `tests/data/golden/gp_eot_case1.txt` follow this
//! rule (the IEKF P to 5e-14; linearising the IEKF's P one iterate earlier would miss it by 3e-10).

use nalgebra::{DMatrix, DVector, Matrix2, Vector2};

use super::TrackError;
use super::model::{CX, CY, Estimate, F0, Model, PSI, check_dims, symmetrize};
use crate::config::StopTest;
use crate::geometry::wrap_angle;

/// How the update is run: the variant keys of the config that concern it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IekfOptions {
    /// Gauss–Newton iterations at most (1 = one EKF step).
    pub max_iterations: usize,
    /// Threshold of the stop test.
    pub tolerance: f64,
    /// ‖δ‖₂ or δᵀ(P⁻)⁻¹δ.
    pub stop: StopTest,
}

impl IekfOptions {
    /// The options of a tracker configuration.
    pub fn from_config(config: &crate::config::TrackerConfig) -> Self {
        Self {
            max_iterations: config.max_iterations,
            tolerance: config.tolerance,
            stop: config.stop,
        }
    }
}

/// The result of one measurement update.
#[derive(Debug, Clone, PartialEq)]
pub struct Updated {
    /// The posterior.
    pub estimate: Estimate,
    /// Gauss–Newton iterations run (0 when no point was usable).
    pub iterations: usize,
    /// True when the stop test passed (always true after a 1-iteration EKF step).
    pub converged: bool,
    /// Points used (points at the centre are skipped).
    pub points_used: usize,
}

/// Buffers reused across points and iterations of one update.
struct Workspace {
    /// Active columns of H: c_x, c_y, ψ, f_0..f_{N−1} (v and ω have zero Jacobian).
    active: Vec<usize>,
    /// G over the active columns, row-major na×na (upper triangle filled).
    g: Vec<f64>,
    /// b over the active columns.
    b: Vec<f64>,
    k: Vec<f64>,
    dk: Vec<f64>,
    h_f: Vec<f64>,
}

impl Workspace {
    fn new(n: usize) -> Self {
        let mut active = vec![CX, CY, PSI];
        active.extend(F0..F0 + n);
        let na = active.len();
        Self {
            active,
            g: vec![0.0; na * na],
            b: vec![0.0; na],
            k: vec![0.0; n],
            dk: vec![0.0; n],
            h_f: vec![0.0; n],
        }
    }
}

/// Accumulates G and b at iterate `xi` (prior mean `x_prior`); returns the number of points used.
fn accumulate(
    model: &Model,
    x_prior: &DVector<f64>,
    xi: &DVector<f64>,
    points: &[Vector2<f64>],
    noise: &[Matrix2<f64>],
    ws: &mut Workspace,
) -> Result<usize, TrackError> {
    let n = model.gp().len();
    let na = ws.active.len();
    ws.g.iter_mut().for_each(|v| *v = 0.0);
    ws.b.iter_mut().for_each(|v| *v = 0.0);
    // d = x⁻ − xⁱ on the active part, ψ wrapped.
    let mut d = vec![0.0; na];
    for (a, &s) in ws.active.iter().enumerate() {
        d[a] = x_prior[s] - xi[s];
    }
    d[2] = wrap_angle(d[2]);
    let at = model.linearization_point(xi);
    let sigma_m2 = model.sigma_m2();
    let mut used = 0;
    for (j, z) in points.iter().enumerate() {
        let Some(lin) = model.linearize_point(&at, z, &mut ws.k, &mut ws.dk, &mut ws.h_f) else {
            continue;
        };
        used += 1;
        let u = lin.u;
        // R_j = N_j + σ_m² I + R_f u uᵀ (N_j the point's sensor covariance, zero without one).
        let w = match noise.get(j) {
            None => {
                // R_j = σ_m² I + R_f u uᵀ has eigenvalues σ_m² (⊥ u) and σ_m² + R_f (along u), so
                // R_j⁻¹ = (I − u uᵀ)/σ_m² + u uᵀ/(σ_m² + R_f).
                let along = sigma_m2 + lin.r_f;
                if !(along > 0.0 && along.is_finite()) {
                    return Err(TrackError::NotPositiveDefinite {
                        what: "point noise R_j",
                    });
                }
                Matrix2::identity() / sigma_m2 + u * u.transpose() * (1.0 / along - 1.0 / sigma_m2)
            }
            Some(n_j) => {
                let r = n_j + Matrix2::identity() * sigma_m2 + u * u.transpose() * lin.r_f;
                let det = r.m11 * r.m22 - r.m12 * r.m21;
                if !(r.m11 > 0.0 && det > 0.0 && det.is_finite()) {
                    return Err(TrackError::NotPositiveDefinite {
                        what: "point noise R_j",
                    });
                }
                Matrix2::new(r.m22, -r.m12, -r.m21, r.m11) / det
            }
        };
        let wu = w * u;
        let s = u.dot(&wu);
        // H_j = [J_k | u h_f] on the active columns, J_k = [∂h/∂c, ∂h/∂ψ] (2×3).
        let jk = nalgebra::Matrix2x3::from_columns(&[
            lin.dh_dc.column(0).into_owned(),
            lin.dh_dc.column(1).into_owned(),
            lin.dh_dpsi,
        ]);
        let h_f = &ws.h_f[..n];
        let d_k = nalgebra::Vector3::new(d[0], d[1], d[2]);
        let hf_d: f64 = h_f.iter().zip(&d[3..]).map(|(a, b)| a * b).sum();
        // e_j = z − h − H_j d.
        let e = z - lin.h - jk * d_k - u * hf_d;
        let we = w * e;
        let wjk = w * jk; // 2×3
        let gkk = jk.transpose() * wjk; // 3×3
        let qk = jk.transpose() * wu; // J_kᵀ R⁻¹ u (3)
        let bk = jk.transpose() * we;
        let ue = u.dot(&we); // uᵀ R⁻¹ e
        for a in 0..3 {
            ws.b[a] += bk[a];
            let row = &mut ws.g[a * na..(a + 1) * na];
            for bcol in a..3 {
                row[bcol] += gkk[(a, bcol)];
            }
            for (g, hf) in row[3..].iter_mut().zip(h_f) {
                *g += qk[a] * hf;
            }
        }
        for i in 0..n {
            ws.b[3 + i] += ue * h_f[i];
            let si = s * h_f[i];
            let row = &mut ws.g[(3 + i) * na + 3..(4 + i) * na];
            for (g, hf) in row[i..].iter_mut().zip(&h_f[i..]) {
                *g += si * hf;
            }
        }
    }
    Ok(used)
}

/// Λ = (P⁻)⁻¹ + G, with G scattered from the active columns; also returns G (n×n).
fn information(p_inv: &DMatrix<f64>, ws: &Workspace) -> (DMatrix<f64>, DMatrix<f64>) {
    let na = ws.active.len();
    let dim = p_inv.nrows();
    let mut g = DMatrix::zeros(dim, dim);
    for a in 0..na {
        for bcol in a..na {
            let v = ws.g[a * na + bcol];
            g[(ws.active[a], ws.active[bcol])] = v;
            g[(ws.active[bcol], ws.active[a])] = v;
        }
    }
    (p_inv + &g, g)
}

/// One measurement update by the iterated EKF (Gauss–Newton), in information form.
///
/// Parameters: the predicted estimate, the frame's contour points (floor frame, metres), the model
/// and the iteration options. Returns the posterior (ψ wrapped) with the iteration count, or an
/// error when P⁻, Λ or P⁺ is not positive definite. No usable point returns the prior unchanged
/// (0 iterations).
///
/// ```
/// use nalgebra::Vector2;
/// use startrack::{Model, StopTest, TrackerConfig};
/// use startrack::internals::track::{predict, update, IekfOptions};
/// let config = TrackerConfig::default();
/// let model = Model::new(&config, &startrack::RobotModel::turtlebot4()).unwrap();
/// let points: Vec<Vector2<f64>> = (0..20)
///     .map(|i| {
///         let a = std::f64::consts::PI * (0.5 + i as f64 / 19.0);
///         Vector2::new(2.0 + 0.17 * a.cos(), 0.17 * a.sin())
///     })
///     .collect();
/// let prior = model.initial_estimate(0.0, &points, &config).unwrap();
/// let options = IekfOptions { max_iterations: 10, tolerance: 1e-6, stop: StopTest::StepNorm };
/// let post = update(&predict(&prior, 0.1, &model).unwrap(), &points, &model, &options).unwrap();
/// assert!((post.estimate.position() - Vector2::new(2.0, 0.0)).norm() < 0.05);
/// ```
pub fn update(
    prior: &Estimate,
    points: &[Vector2<f64>],
    model: &Model,
    options: &IekfOptions,
) -> Result<Updated, TrackError> {
    update_with_noise(prior, points, &[], model, options)
}

/// [`update`] with each point's own sensor covariance `noise[j]` (floor frame, m², as
/// [`crate::track::Contour::noise`]) added to R_j = σ_m² I + R_f u uᵀ; an empty `noise` is the
/// paper's R_j. Points beyond `noise.len()` get no sensor term.
pub fn update_with_noise(
    prior: &Estimate,
    points: &[Vector2<f64>],
    noise: &[Matrix2<f64>],
    model: &Model,
    options: &IekfOptions,
) -> Result<Updated, TrackError> {
    let dim = model.state_dim();
    check_dims(prior, dim)?;
    let p_prior = &prior.p;
    let p_inv = spd_inverse(
        p_prior
            .clone()
            .cholesky()
            .ok_or(TrackError::NotPositiveDefinite {
                what: "prior covariance P⁻",
            })?,
    );
    let mut ws = Workspace::new(model.gp().len());
    let x_prior = &prior.x;
    let mut xi = x_prior.clone();
    let mut used = accumulate(model, x_prior, &xi, points, noise, &mut ws)?;
    if used == 0 {
        return Ok(Updated {
            estimate: prior.clone(),
            iterations: 0,
            converged: true,
            points_used: 0,
        });
    }
    let max_iterations = options.max_iterations.max(1);
    let mut iterations = 0;
    let mut converged = false;
    let mut lambda_g = information(&p_inv, &ws);
    while iterations < max_iterations {
        let (lambda, _) = &lambda_g;
        let chol = lambda
            .clone()
            .cholesky()
            .ok_or(TrackError::NotPositiveDefinite {
                what: "information matrix Λ = (P⁻)⁻¹ + HᵀR⁻¹H",
            })?;
        let mut b = DVector::zeros(dim);
        for (a, &s) in ws.active.iter().enumerate() {
            b[s] = ws.b[a];
        }
        let step = chol.solve(&b);
        let mut next = x_prior + step;
        next[PSI] = wrap_angle(next[PSI]);
        let mut delta = &next - &xi;
        delta[PSI] = wrap_angle(delta[PSI]);
        iterations += 1;
        let small = match options.stop {
            StopTest::StepNorm => delta.norm() < options.tolerance,
            StopTest::Mahalanobis => (&p_inv * &delta).dot(&delta) < options.tolerance,
        };
        xi = next;
        if !xi.iter().all(|v| v.is_finite()) {
            return Err(TrackError::NonFinite {
                what: "state after a Gauss–Newton step",
            });
        }
        if small || iterations == max_iterations {
            converged = small;
            if small && max_iterations > 1 {
                // Converged: P⁺ from H, R, K re-evaluated at the final iterate.
                used = accumulate(model, x_prior, &xi, points, noise, &mut ws)?;
                lambda_g = information(&p_inv, &ws);
            }
            break;
        }
        used = accumulate(model, x_prior, &xi, points, noise, &mut ws)?;
        lambda_g = information(&p_inv, &ws);
    }
    if max_iterations == 1 {
        converged = true;
    }
    // Joseph form (I − KH) P⁻ (I − KH)ᵀ + K R Kᵀ = Λ⁻¹ (module docs), from Λ's Cholesky factor.
    let (lambda, _) = lambda_g;
    let mut p = spd_inverse(lambda.cholesky().ok_or(TrackError::NotPositiveDefinite {
        what: "information matrix Λ for P⁺",
    })?);
    symmetrize(&mut p);
    if !p.iter().all(|v| v.is_finite()) {
        return Err(TrackError::NonFinite {
            what: "posterior covariance P⁺",
        });
    }
    Ok(Updated {
        estimate: Estimate {
            stamp_s: prior.stamp_s,
            x: xi,
            p,
            axis_fixed: prior.axis_fixed,
        },
        iterations,
        converged,
        points_used: used,
    })
}

/// The Kalman update of the centre alone by a measured centre `z` with isotropic std `sigma_m`
/// (H selects (c_x, c_y), R = σ² I): for a detection that is the track's but has no contour point
/// in the height band (`docs/tracker.md`, "Track management", step 4). Joseph form, so P stays
/// symmetric positive semi-definite.
pub fn update_centre(
    prior: &Estimate,
    z: &Vector2<f64>,
    sigma_m: f64,
) -> Result<Estimate, TrackError> {
    let p = &prior.p;
    let n = p.nrows();
    let s = prior.pos_cov() + Matrix2::identity() * sigma_m.powi(2);
    let s_inv = s.try_inverse().ok_or(TrackError::NotPositiveDefinite {
        what: "centre innovation covariance",
    })?;
    // K = P Hᵀ S⁻¹: P's first two columns times S⁻¹.
    let k = p.columns(CX, 2) * s_inv;
    let innovation = z - prior.position();
    let mut x = prior.x.clone();
    x += &k * innovation;
    x[PSI] = wrap_angle(x[PSI]);
    let mut i_kh = DMatrix::<f64>::identity(n, n);
    for r in 0..n {
        i_kh[(r, CX)] -= k[(r, 0)];
        i_kh[(r, CY)] -= k[(r, 1)];
    }
    let mut p_new = &i_kh * p * i_kh.transpose() + &k * k.transpose() * sigma_m.powi(2);
    symmetrize(&mut p_new);
    let estimate = Estimate {
        stamp_s: prior.stamp_s,
        x,
        p: p_new,
        axis_fixed: prior.axis_fixed,
    };
    if estimate.is_finite() {
        Ok(estimate)
    } else {
        Err(TrackError::NonFinite { what: "estimate" })
    }
}

/// A⁻¹ = L⁻ᵀ L⁻¹ from the Cholesky factor A = L Lᵀ, in n³/3 multiply-adds (nalgebra's
/// `Cholesky::inverse` solves against the identity, several times slower at n = 16).
fn spd_inverse(chol: nalgebra::Cholesky<f64, nalgebra::Dyn>) -> DMatrix<f64> {
    let l = chol.unpack();
    let n = l.nrows();
    let lf = l.as_slice();
    // L⁻¹, lower triangular, column j by forward substitution on e_j, column-oriented (axpy on the
    // contiguous columns of L).
    let mut li = DMatrix::<f64>::zeros(n, n);
    {
        let out = li.as_mut_slice();
        for j in 0..n {
            let x = &mut out[j * n..(j + 1) * n];
            x[j] = 1.0;
            for k in j..n {
                let lk = &lf[k * n..(k + 1) * n];
                let xk = x[k] / lk[k];
                x[k] = xk;
                for (xi, lik) in x[k + 1..].iter_mut().zip(&lk[k + 1..]) {
                    *xi -= lik * xk;
                }
            }
        }
    }
    // (L⁻ᵀ L⁻¹)[i][j] = Σ_{k ≥ max(i, j)} L⁻¹[k][i] L⁻¹[k][j]: dot products of columns' tails.
    let mut inv = DMatrix::<f64>::zeros(n, n);
    let flat = li.as_slice();
    for j in 0..n {
        let cj = &flat[j * n..(j + 1) * n];
        for i in j..n {
            let ci = &flat[i * n..(i + 1) * n];
            let v: f64 = ci[i..].iter().zip(&cj[i..]).map(|(a, b)| a * b).sum();
            inv[(i, j)] = v;
            inv[(j, i)] = v;
        }
    }
    inv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spd_inverse_matches_nalgebra() {
        for n in [1, 2, 5, 16] {
            let b = DMatrix::from_fn(n, n, |i, j| ((i * 5 + j * 11 + 1) as f64).sin());
            let a = &b * b.transpose() + DMatrix::identity(n, n) * 0.1;
            let want = a.clone().try_inverse().unwrap();
            let got = spd_inverse(a.clone().cholesky().unwrap());
            assert!((&got - &want).amax() < 1e-9 * want.amax(), "{n}");
            assert!((&got * &a - DMatrix::identity(n, n)).amax() < 1e-9);
        }
    }

    #[test]
    fn the_centre_update_is_the_textbook_kalman_update() {
        let n = 8;
        let b = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3 + 2) as f64).cos() * 0.1);
        let p = &b * b.transpose() + DMatrix::identity(n, n) * 0.01;
        let x = DVector::from_fn(n, |i, _| 0.1 * i as f64);
        let prior = Estimate {
            stamp_s: 1.0,
            x: x.clone(),
            p: p.clone(),
            axis_fixed: false,
        };
        let z = Vector2::new(0.3, -0.2);
        let sigma = 0.1;
        let got = update_centre(&prior, &z, sigma).unwrap();
        // Dense: H = [I₂ 0], K = P Hᵀ (H P Hᵀ + R)⁻¹, P⁺ = (I − K H) P.
        let mut h = DMatrix::zeros(2, n);
        h[(0, CX)] = 1.0;
        h[(1, CY)] = 1.0;
        let s = &h * &p * h.transpose() + DMatrix::identity(2, 2) * sigma * sigma;
        let k = &p * h.transpose() * s.try_inverse().unwrap();
        let zd = DVector::from_column_slice(&[z.x, z.y]);
        let mut want_x = &x + &k * (zd - &h * &x);
        want_x[PSI] = wrap_angle(want_x[PSI]);
        let want_p = (DMatrix::identity(n, n) - &k * &h) * &p;
        assert!((&got.x - &want_x).amax() < 1e-12);
        assert!((&got.p - &want_p).amax() < 1e-12);
        // The centre moves towards z and its variance shrinks.
        assert!((got.position() - z).norm() < (prior.position() - z).norm());
        assert!(got.pos_cov().trace() < prior.pos_cov().trace());
    }
}
