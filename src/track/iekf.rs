//! The iterated EKF measurement update in information form (`GP_EOT.md`, "Iterated EKF"; Baerveldt
//! et al. 2023).
//!
//! Takes the predicted estimate and one frame's contour points; gives the posterior. Each
//! Gauss–Newton iterate xⁱ linearises every point, and the 2×2 blocks R_j⁻¹ are applied one point at
//! a time into G = Σ H_jᵀ R_j⁻¹ H_j and b = Σ H_jᵀ R_j⁻¹ e_j, e_j = z_j − h_j(xⁱ) − H_j (x⁻ − xⁱ); then
//! xⁱ⁺¹ = x⁻ + Λ⁻¹ b with Λ = (P⁻)⁻¹ + G, which equals x⁻ + K [z − h(xⁱ) − H (x⁻ − xⁱ)] because
//! K = P⁻Hᵀ(HP⁻Hᵀ + R)⁻¹ = Λ⁻¹HᵀR⁻¹. No 2m×2m matrix is formed.
//!
//! Covariance: the Joseph form P⁺ = (I − KH) P⁻ (I − KH)ᵀ + K R Kᵀ is computed exactly as
//! A P⁻ Aᵀ + Λ⁻¹ G Λ⁻¹ with A = I − KH = I − Λ⁻¹G: both terms are n×n, since
//! K R Kᵀ = Λ⁻¹HᵀR⁻¹ R R⁻¹HΛ⁻¹ = Λ⁻¹GΛ⁻¹. (Algebraically this is Λ⁻¹, since A P⁻ = Λ⁻¹ and
//! A P⁻Aᵀ + Λ⁻¹GΛ⁻¹ = Λ⁻¹((P⁻)⁻¹ + G)Λ⁻¹; the Joseph form keeps it symmetric PSD under rounding, and
//! the tests check it against the dense 2m-row formula.)
//!
//! Where H, R, K are evaluated: when the stop test passes, at the final iterate (re-linearised there);
//! when the iteration budget runs out first — always for a one-step EKF — at the iterate the last
//! step was computed from, i.e. the Joseph form of the gain actually applied (for the EKF: at x⁻, the
//! textbook EKF covariance). Both golden vectors of `golden/gp_eot_case1.txt` follow this rule (the
//! IEKF P to 5e-14; linearising the IEKF's P one iterate earlier would miss it by 3e-10).

use nalgebra::{DMatrix, DVector, Vector2};

use super::TrackError;
use super::config::StopTest;
use super::model::{CX, CY, Estimate, F0, Model, PSI, check_dims, symmetrize, wrap_angle};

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
    j0: Vec<f64>,
    j1: Vec<f64>,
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
            j0: vec![0.0; na],
            j1: vec![0.0; na],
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
    for z in points {
        let Some(lin) =
            model.linearize_point(&at, z, &mut ws.k, &mut ws.dk, &mut ws.h_f)
        else {
            continue;
        };
        used += 1;
        // Rows of H_j on the active columns.
        ws.j0[0] = lin.dh_dc[(0, 0)];
        ws.j0[1] = lin.dh_dc[(0, 1)];
        ws.j0[2] = lin.dh_dpsi[0];
        ws.j1[0] = lin.dh_dc[(1, 0)];
        ws.j1[1] = lin.dh_dc[(1, 1)];
        ws.j1[2] = lin.dh_dpsi[1];
        for i in 0..n {
            ws.j0[3 + i] = lin.u.x * ws.h_f[i];
            ws.j1[3 + i] = lin.u.y * ws.h_f[i];
        }
        // R_j⁻¹ = (I − u uᵀ)/σ_m² + u uᵀ/(σ_m² + R_f): R_j's eigenvalues are σ_m² and σ_m² + R_f.
        let along = sigma_m2 + lin.r_f;
        if !(along > 0.0 && along.is_finite()) {
            return Err(TrackError::NotPositiveDefinite {
                what: "point noise R_j",
            });
        }
        let (ux, uy) = (lin.u.x, lin.u.y);
        let c = 1.0 / along - 1.0 / sigma_m2;
        let w00 = 1.0 / sigma_m2 + c * ux * ux;
        let w01 = c * ux * uy;
        let w11 = 1.0 / sigma_m2 + c * uy * uy;
        // e_j = z − h − H_j d.
        let (mut hd0, mut hd1) = (0.0, 0.0);
        for a in 0..na {
            hd0 += ws.j0[a] * d[a];
            hd1 += ws.j1[a] * d[a];
        }
        let e0 = z.x - lin.h.x - hd0;
        let e1 = z.y - lin.h.y - hd1;
        let (we0, we1) = (w00 * e0 + w01 * e1, w01 * e0 + w11 * e1);
        for a in 0..na {
            let (ja0, ja1) = (ws.j0[a], ws.j1[a]);
            ws.b[a] += ja0 * we0 + ja1 * we1;
            // (W J)ᵀ row a, then G[a][b] += Σ_r (WJ)[r][a] J[r][b] for b ≥ a.
            let (wa0, wa1) = (w00 * ja0 + w01 * ja1, w01 * ja0 + w11 * ja1);
            let row = &mut ws.g[a * na..(a + 1) * na];
            for bcol in a..na {
                row[bcol] += wa0 * ws.j0[bcol] + wa1 * ws.j1[bcol];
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
/// use startrack::track::{predict, update, IekfOptions, Model, StopTest, TrackerConfig};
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
    let dim = model.state_dim();
    check_dims(prior, dim)?;
    let p_prior = &prior.p;
    let p_inv = p_prior
        .clone()
        .cholesky()
        .ok_or(TrackError::NotPositiveDefinite {
            what: "prior covariance P⁻",
        })?
        .inverse();
    let mut ws = Workspace::new(model.gp().len());
    let x_prior = &prior.x;
    let mut xi = x_prior.clone();
    let mut used = accumulate(model, x_prior, &xi, points, &mut ws)?;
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
                used = accumulate(model, x_prior, &xi, points, &mut ws)?;
                lambda_g = information(&p_inv, &ws);
            }
            break;
        }
        used = accumulate(model, x_prior, &xi, points, &mut ws)?;
        lambda_g = information(&p_inv, &ws);
    }
    if max_iterations == 1 {
        converged = true;
    }
    // Joseph form: A P⁻ Aᵀ + Λ⁻¹ G Λ⁻¹, A = I − Λ⁻¹ G.
    let (lambda, g) = lambda_g;
    let lambda_inv = lambda
        .cholesky()
        .ok_or(TrackError::NotPositiveDefinite {
            what: "information matrix Λ for P⁺",
        })?
        .inverse();
    let lg = &lambda_inv * &g;
    let a = DMatrix::identity(dim, dim) - &lg;
    let mut p = &a * p_prior * a.transpose() + &lg * &lambda_inv;
    symmetrize(&mut p);
    if !p.iter().all(|v| v.is_finite()) || p.clone().cholesky().is_none() {
        return Err(TrackError::NotPositiveDefinite {
            what: "posterior covariance P⁺",
        });
    }
    Ok(Updated {
        estimate: Estimate {
            stamp_s: prior.stamp_s,
            x: xi,
            p,
        },
        iterations,
        converged,
        points_used: used,
    })
}
