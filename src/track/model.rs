//! The GP-EOT state, its constant-velocity motion model with extent forgetting, and the contour
//! measurement model with its exact Jacobian (`docs/tracker.md`, "State", "Motion model", "Measurement
//! model").
//!
//! State `x = [c_x, c_y, ψ, v_x, v_y, ω, f_0 … f_{N−1}]`. N comes from the config, so the state is a
//! `DVector`/`DMatrix`: a fixed 16-state would only speed up the dense 16×16 part (Cholesky factors,
//! solves, one SPD inverse), about a quarter of an update's time in a profile of the 60-point
//! bench; the per-point linearisation, which dominates, works on slices either way. [`predict`] applies
//! F = \[\[1,T\],\[0,1\]\] ⊗ I₃ and the forgetting e^{−ηT} as row and column operations on P (no dense
//! 16×16 product); [`Model::linearize_point`] gives h_j, its Jacobian blocks and R_j for one point.

use nalgebra::{DMatrix, DVector, Matrix2, Vector2};

use super::TrackError;
use super::gp::{Gp, MeanShape};
use super::learnt::{LearntShape, fix_axis_to_motion, principal_axis_rad};
use crate::config::{GpMean, Motion, PriorShape, ShapeKnowledge, TrackerConfig};
use crate::geometry::wrap_angle;
use crate::robot::RobotModel;

/// Index of c_x in the state.
pub const CX: usize = 0;
/// Index of c_y.
pub const CY: usize = 1;
/// Index of ψ, the angle the radii are measured from.
pub const PSI: usize = 2;
/// Index of v_x.
pub const VX: usize = 3;
/// Index of v_y.
pub const VY: usize = 4;
/// Index of ω, the yaw rate.
pub const OMEGA: usize = 5;
/// Index of f_0, the first radius.
pub const F0: usize = 6;

/// Points closer than this to the centre carry no direction and are skipped (as are points at a
/// non-finite distance), in metres.
pub const RHO_MIN_M: f64 = 1e-6;

/// A Gaussian state estimate at a time stamp.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Time of the estimate, in seconds.
    pub stamp_s: f64,
    /// Mean `[c_x, c_y, ψ, v_x, v_y, ω, f_0 … f_{N−1}]`.
    pub x: DVector<f64>,
    /// Covariance of `x`.
    pub p: DMatrix<f64>,
    /// The body angles' labelling is fixed: for a learnt elongated shape ([`Model::elongated`]),
    /// ψ was turned by quarter turns to the track's first motion ([`predict`]); until then ψ is
    /// the points' principal axis, known up to a quarter turn. Always false for other shapes.
    pub axis_fixed: bool,
}

impl Estimate {
    /// The centre (c_x, c_y), in metres.
    pub fn position(&self) -> Vector2<f64> {
        Vector2::new(self.x[CX], self.x[CY])
    }

    /// The velocity (v_x, v_y), in m/s.
    pub fn velocity(&self) -> Vector2<f64> {
        Vector2::new(self.x[VX], self.x[VY])
    }

    /// ψ, in radians.
    pub fn psi(&self) -> f64 {
        self.x[PSI]
    }

    /// ω, in rad/s.
    pub fn yaw_rate(&self) -> f64 {
        self.x[OMEGA]
    }

    /// The radii f_i at body angles 2π i / N, in metres.
    pub fn radii(&self) -> &[f64] {
        &self.x.as_slice()[F0..]
    }

    /// The 2×2 covariance of the centre.
    pub fn pos_cov(&self) -> Matrix2<f64> {
        self.p.fixed_view::<2, 2>(CX, CX).into_owned()
    }

    /// sqrt((pxx + pyy)/2), in metres.
    pub fn pos_std_m(&self) -> f64 {
        ((self.p[(CX, CX)] + self.p[(CY, CY)]) / 2.0)
            .max(0.0)
            .sqrt()
    }

    /// True when every entry of x and P is finite.
    pub fn is_finite(&self) -> bool {
        self.x.iter().all(|v| v.is_finite()) && self.p.iter().all(|v| v.is_finite())
    }
}

/// One contour point's measurement model linearised at a state (docs/tracker.md, "Measurement model").
///
/// ∂h/∂f = u H_f(θ_j), with H_f written by [`Model::linearize_point`] into its `h_f` buffer;
/// ∂h/∂v = ∂h/∂ω = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointLinearization {
    /// h_j(x) = c + u r_j.
    pub h: Vector2<f64>,
    /// ∂h/∂c.
    pub dh_dc: Matrix2<f64>,
    /// ∂h/∂ψ.
    pub dh_dpsi: Vector2<f64>,
    /// u = (z − c)/‖z − c‖.
    pub u: Vector2<f64>,
    /// R_f(θ_j), the GP variance of the radius.
    pub r_f: f64,
    /// r_j, the radius at the point's body angle.
    pub r: f64,
}

/// The state quantities a linearisation reuses for every point: c, ψ and α = K⁻¹(f − m(Θ)).
#[derive(Debug, Clone)]
pub struct LinearizationPoint {
    c: Vector2<f64>,
    cos_psi: f64,
    sin_psi: f64,
    alpha: Vec<f64>,
}

/// The filter's model: GP, noise levels and the prior extent, built once from the config.
#[derive(Debug, Clone)]
pub struct Model {
    gp: Gp,
    /// The prior contour used to start a track (whatever `gp_mean` is).
    prior_shape: MeanShape,
    sigma_c2: f64,
    sigma_psi2: f64,
    sigma_m2: f64,
    eta_per_s: f64,
    motion: Motion,
    /// See [`Model::elongated`].
    elongated: bool,
    /// The footprint's long axis is the body x axis (else y): where the principal axis puts ψ.
    long_axis_x: bool,
    /// The speed from which the first motion fixes the body angles (`heading_min_speed_mps`).
    pub(super) min_speed_mps: f64,
}

impl Model {
    /// The model of `config`, with the prior extent from `robot` when the config asks for it.
    pub fn new(config: &TrackerConfig, robot: &RobotModel) -> Result<Self, TrackError> {
        config.validate()?;
        let learnt = LearntShape::of(config, robot);
        let rectangle = || {
            let (lo, hi) = robot.bounds();
            MeanShape::Rectangle {
                length_m: hi.x - lo.x,
                width_m: hi.y - lo.y,
            }
        };
        let prior_shape = match config.prior_shape {
            _ if config.shape == ShapeKnowledge::Learn => MeanShape::Circle {
                radius_m: learnt.radius_m,
            },
            PriorShape::Robot if learnt.elongated => rectangle(),
            PriorShape::Robot => MeanShape::Circle {
                radius_m: robot.footprint_radius_m(),
            },
            PriorShape::RobotCircle => MeanShape::Circle {
                radius_m: robot.footprint_radius_m(),
            },
            PriorShape::RobotRectangle => rectangle(),
            PriorShape::Circle => MeanShape::Circle {
                radius_m: config.prior_radius_m,
            },
            PriorShape::Rectangle => MeanShape::Rectangle {
                length_m: config.prior_length_m,
                width_m: config.prior_width_m,
            },
        };
        if let MeanShape::Circle { radius_m: r } = prior_shape
            && !(r.is_finite() && r > 0.0)
        {
            return Err(TrackError::InvalidPrior { radius_m: r });
        }
        let mean = match config.gp_mean {
            GpMean::Prior => prior_shape,
            GpMean::Zero => MeanShape::Zero,
        };
        let gp = Gp::new(
            config.test_angle_count(),
            learnt.sigma_f_m,
            learnt.sigma_r_m,
            config.sigma_n_m,
            config.length_scale_rad,
            config.kernel_derivative,
            mean,
        )?;
        Ok(Self {
            gp,
            prior_shape,
            sigma_c2: config.sigma_c * config.sigma_c,
            sigma_psi2: config.sigma_psi * config.sigma_psi,
            motion: config.motion,
            sigma_m2: config.sigma_m_m * config.sigma_m_m,
            eta_per_s: config.forgetting_per_s,
            elongated: learnt.elongated,
            long_axis_x: {
                let (lo, hi) = robot.bounds();
                hi.x - lo.x >= hi.y - lo.y
            },
            min_speed_mps: config.heading_min_speed_mps,
        })
    }

    /// True when ψ starts from the points' principal axis and the body angles follow the first
    /// motion: the description's footprint is not round (its outer radius more than 5 % above
    /// its inner one).
    pub fn elongated(&self) -> bool {
        self.elongated
    }

    /// The GP extent model.
    pub fn gp(&self) -> &Gp {
        &self.gp
    }

    /// The prior contour a track starts from.
    pub fn prior_shape(&self) -> &MeanShape {
        &self.prior_shape
    }

    /// The state dimension 6 + N.
    pub fn state_dim(&self) -> usize {
        F0 + self.gp.len()
    }

    /// σ_m², the point noise variance.
    pub fn sigma_m2(&self) -> f64 {
        self.sigma_m2
    }

    /// The quantities every point's linearisation at `x` shares.
    pub fn linearization_point(&self, x: &DVector<f64>) -> LinearizationPoint {
        let n = self.gp.len();
        let m = self.gp.mean_theta();
        let k_inv = self.gp.k_inv();
        let mut alpha = vec![0.0; n];
        for (j, d) in (0..n).map(|j| (j, x[F0 + j] - m[j])) {
            for (i, a) in alpha.iter_mut().enumerate() {
                *a += k_inv[(i, j)] * d;
            }
        }
        LinearizationPoint {
            c: Vector2::new(x[CX], x[CY]),
            cos_psi: x[PSI].cos(),
            sin_psi: x[PSI].sin(),
            alpha,
        }
    }

    /// h_j, ∂h_j/∂(c, ψ), u and R_f for contour point `z` at `at`; H_f(θ_j) goes to `h_f`. `k` and
    /// `dk` are scratch of length N. `None` when `z` is within [`RHO_MIN_M`] of the centre.
    #[inline]
    pub fn linearize_point(
        &self,
        at: &LinearizationPoint,
        z: &Vector2<f64>,
        k: &mut [f64],
        dk: &mut [f64],
        h_f: &mut [f64],
    ) -> Option<PointLinearization> {
        let w = z - at.c;
        let rho = w.norm();
        if !rho.is_finite() || rho < RHO_MIN_M {
            return None;
        }
        let u = w / rho;
        // Body angle θ = atan2(w) − ψ, through its cosine and sine.
        let cos_t = u.x * at.cos_psi + u.y * at.sin_psi;
        let sin_t = u.y * at.cos_psi - u.x * at.sin_psi;
        self.gp.kernel_rows(cos_t, sin_t, k, dk);
        let (m, dm) = self.gp.mean().radius_cs(cos_t, sin_t);
        let n = self.gp.len();
        let (mut r, mut dr) = (m, dm);
        for ((ki, dki), ai) in k[..n].iter().zip(&dk[..n]).zip(&at.alpha) {
            r += ki * ai;
            dr += dki * ai;
        }
        // H_fᵀ = K⁻¹ k as a sum of columns (independent accumulators, vectorisable), and
        // R_f = k(θ,θ) − H_f k.
        let k_inv = self.gp.k_inv().as_slice();
        let k = &k[..n];
        let h_f = &mut h_f[..n];
        h_f.fill(0.0);
        for (col, ki) in k_inv.chunks_exact(n).zip(k) {
            for (hj, c) in h_f.iter_mut().zip(col) {
                *hj += c * ki;
            }
        }
        let quad: f64 = h_f.iter().zip(k).map(|(a, b)| a * b).sum();
        let r_f = self.gp.prior_variance() - quad;
        let u_perp = Vector2::new(-u.y, u.x);
        let uut = u * u.transpose();
        // docs/tracker.md: ∂h/∂c = I − (r/ρ)(I − u uᵀ) − (r'/ρ) u u⊥ᵀ, ∂h/∂ψ = −u r'.
        let dh_dc = Matrix2::identity()
            - (Matrix2::identity() - uut) * (r / rho)
            - u * u_perp.transpose() * (dr / rho);
        Some(PointLinearization {
            h: at.c + u * r,
            dh_dc,
            dh_dpsi: -u * dr,
            u,
            r_f,
            r,
        })
    }

    /// R_j = σ_m² I + u uᵀ R_f.
    pub fn point_noise(&self, lin: &PointLinearization) -> Matrix2<f64> {
        Matrix2::identity() * self.sigma_m2 + lin.u * lin.u.transpose() * lin.r_f
    }

    /// The body angle θ_j = (atan2(w) − ψ) mod 2π of point `z` for state `x`.
    pub fn body_angle(&self, x: &DVector<f64>, z: &Vector2<f64>) -> f64 {
        let w = z - Vector2::new(x[CX], x[CY]);
        (w.y.atan2(w.x) - x[PSI]).rem_euclid(std::f64::consts::TAU)
    }

    /// The whole frame's model, stacked (2m rows; for tests and comparisons, not the filter's hot
    /// path): h, H (2m × (6+N)) and the R_j blocks. Points at the centre are left out.
    pub fn measurement_model(
        &self,
        x: &DVector<f64>,
        points: &[Vector2<f64>],
    ) -> (DVector<f64>, DMatrix<f64>, Vec<Matrix2<f64>>) {
        let n = self.gp.len();
        let at = self.linearization_point(x);
        let (mut k, mut dk, mut hf) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let lins: Vec<(PointLinearization, Vec<f64>)> = points
            .iter()
            .filter_map(|z| {
                self.linearize_point(&at, z, &mut k, &mut dk, &mut hf)
                    .map(|l| (l, hf.clone()))
            })
            .collect();
        let m = lins.len();
        let mut h = DVector::zeros(2 * m);
        let mut jac = DMatrix::zeros(2 * m, self.state_dim());
        let mut r = Vec::with_capacity(m);
        for (j, (lin, hf)) in lins.iter().enumerate() {
            for row in 0..2 {
                h[2 * j + row] = lin.h[row];
                jac[(2 * j + row, CX)] = lin.dh_dc[(row, 0)];
                jac[(2 * j + row, CY)] = lin.dh_dc[(row, 1)];
                jac[(2 * j + row, PSI)] = lin.dh_dpsi[row];
                for i in 0..n {
                    jac[(2 * j + row, F0 + i)] = lin.u[row] * hf[i];
                }
            }
            r.push(self.point_noise(lin));
        }
        (h, jac, r)
    }

    /// The initial estimate of a track from its first contour points (docs/tracker.md,
    /// "Initialisation"): centre = centroid moved away from the sensor (the floor-frame origin) by
    /// 2r₀/π, ψ = 0, velocity 0, radii = the prior contour, P_f = K(Θ,Θ). `None` for no finite point.
    pub fn initial_estimate(
        &self,
        stamp_s: f64,
        points: &[Vector2<f64>],
        config: &TrackerConfig,
    ) -> Option<Estimate> {
        let finite = points.iter().filter(|p| p.x.is_finite() && p.y.is_finite());
        let (sum, count) = finite.fold((Vector2::zeros(), 0usize), |(s, c), p| (s + p, c + 1));
        if count == 0 {
            return None;
        }
        let centroid = sum / count as f64;
        let r0 = self.prior_shape.mean_radius(self.gp.len());
        let dist = centroid.norm();
        let centre = if dist > 1e-9 {
            centroid + centroid / dist * (2.0 * r0 / std::f64::consts::PI)
        } else {
            centroid
        };
        let dim = self.state_dim();
        let mut x = DVector::zeros(dim);
        x[CX] = centre.x;
        x[CY] = centre.y;
        for (i, &t) in self.gp.test_angles().iter().enumerate() {
            x[F0 + i] = self.prior_shape.radius(t);
        }
        let mut p = DMatrix::zeros(dim, dim);
        let sp = config.initial_position_std_m.powi(2);
        let sv = config.initial_velocity_std_mps.powi(2);
        p[(CX, CX)] = sp;
        p[(CY, CY)] = sp;
        p[(PSI, PSI)] = config.initial_psi_std_rad.powi(2);
        p[(VX, VX)] = sv;
        p[(VY, VY)] = sv;
        p[(OMEGA, OMEGA)] = config.initial_yaw_rate_std_rps.powi(2);
        p.view_mut((F0, F0), (self.gp.len(), self.gp.len()))
            .copy_from(self.gp.k_prior());
        if self.elongated
            && let Some(axis) = principal_axis_rad(points)
        {
            // The points' long axis is the footprint's: body x, or body y for a wide robot.
            x[PSI] = if self.long_axis_x {
                axis
            } else {
                wrap_angle(axis - std::f64::consts::FRAC_PI_2)
            };
        }
        Some(Estimate {
            stamp_s,
            x,
            p,
            axis_fixed: false,
        })
    }
}

/// The motion step over `dt_s` ≥ 0 (docs/tracker.md, "Motion model"): constant velocity on (c, ψ), the
/// extent decaying towards m(Θ) (or 0 with `gp_mean = zero`) by e^{−η T}, Q_kin and Q_f = (1 −
/// e^{−2ηT}) K.
///
/// F is applied as row and column operations (O(n²), no 16×16 product). `dt_s = 0` returns the
/// estimate unchanged, but for the one relabelling of an elongated shape's body angles on its first
/// motion (`fix_axis_to_motion`); a negative or non-finite interval is an error.
pub fn predict(estimate: &Estimate, dt_s: f64, model: &Model) -> Result<Estimate, TrackError> {
    let dim = model.state_dim();
    check_dims(estimate, dim)?;
    if !(dt_s.is_finite() && dt_s >= 0.0) {
        return Err(TrackError::InvalidInterval { dt_s });
    }
    let t = dt_s;
    let a = (-model.eta_per_s * t).exp();
    let n = model.gp.len();
    let m = model.gp.mean_theta();

    let mut x = estimate.x.clone();
    let mut p = estimate.p.clone();
    match model.motion {
        Motion::ConstantVelocity => {
            for d in 0..3 {
                x[d] += t * x[d + 3];
            }
            // P ← F P Fᵀ: rows then columns. F = [[I, T I], [0, I]] on the kinematics, a I on the
            // extent.
            for col in 0..dim {
                let mut c = p.column_mut(col);
                for d in 0..3 {
                    c[d] += t * c[d + 3];
                }
                for i in F0..dim {
                    c[i] *= a;
                }
            }
            for d in 0..3 {
                for i in 0..dim {
                    p[(i, d)] += t * p[(i, d + 3)];
                }
            }
            for col in F0..dim {
                p.column_mut(col).scale_mut(a);
            }
        }
        Motion::CoordinatedTurn => {
            let f = coordinated_turn(&mut x, t);
            // P ← F P Fᵀ with F = diag(F_kin, a I): the kinematic rows and columns by the 6×6
            // F_kin, the extent ones scaled by a.
            let mut rows = DMatrix::zeros(F0, dim);
            for r in 0..F0 {
                for k in 0..F0 {
                    let fk = f[(r, k)];
                    if fk != 0.0 {
                        for col in 0..dim {
                            rows[(r, col)] += fk * p[(k, col)];
                        }
                    }
                }
            }
            for col in 0..dim {
                for r in 0..F0 {
                    p[(r, col)] = rows[(r, col)];
                }
                for i in F0..dim {
                    p[(i, col)] *= a;
                }
            }
            let mut cols = DMatrix::zeros(dim, F0);
            for c in 0..F0 {
                for k in 0..F0 {
                    let fk = f[(c, k)];
                    if fk != 0.0 {
                        for i in 0..dim {
                            cols[(i, c)] += fk * p[(i, k)];
                        }
                    }
                }
            }
            for c in 0..F0 {
                for i in 0..dim {
                    p[(i, c)] = cols[(i, c)];
                }
            }
            for col in F0..dim {
                p.column_mut(col).scale_mut(a);
            }
        }
    }
    x[PSI] = wrap_angle(x[PSI]);
    for i in 0..n {
        x[F0 + i] = m[i] + a * (x[F0 + i] - m[i]);
    }

    // Q_kin = [[T³/3, T²/2], [T²/2, T]] ⊗ diag(σ_c², σ_c², σ_ψ²).
    let (t2, t3) = (t * t / 2.0, t * t * t / 3.0);
    for (d, q) in [model.sigma_c2, model.sigma_c2, model.sigma_psi2]
        .into_iter()
        .enumerate()
    {
        p[(d, d)] += t3 * q;
        p[(d, d + 3)] += t2 * q;
        p[(d + 3, d)] += t2 * q;
        p[(d + 3, d + 3)] += t * q;
    }
    let qf = 1.0 - a * a;
    if qf > 0.0 {
        let k = model.gp.k_prior();
        for j in 0..n {
            for i in 0..n {
                p[(F0 + i, F0 + j)] += qf * k[(i, j)];
            }
        }
    }
    symmetrize(&mut p);
    let mut predicted = Estimate {
        stamp_s: estimate.stamp_s + dt_s,
        x,
        p,
        axis_fixed: estimate.axis_fixed,
    };
    if model.elongated && !predicted.axis_fixed {
        fix_axis_to_motion(&mut predicted, model);
    }
    Ok(predicted)
}

/// Moves the kinematic part of `x` by the coordinated-turn model over `t` seconds and returns its
/// Jacobian F_kin (6×6, state order c_x, c_y, ψ, v_x, v_y, ω): the velocity turns by θ = ωT,
/// v' = R(θ) v, the centre moves along the arc, c' = c + S v + C J v with S = sin θ / ω,
/// C = (1 − cos θ)/ω and J the 90° rotation, ψ' = ψ + ωT, ω' = ω. Near ω = 0, S and C and their
/// ω-derivatives come from their series (the constant-velocity model in the limit).
pub(crate) fn coordinated_turn(x: &mut DVector<f64>, t: f64) -> nalgebra::Matrix6<f64> {
    let (vx, vy, w) = (x[VX], x[VY], x[OMEGA]);
    let th = w * t;
    let (sn, cs) = th.sin_cos();
    let (s, c, ds, dc) = if th.abs() < 1e-4 {
        let t2 = t * t;
        (
            t * (1.0 - th * th / 6.0),
            t * th / 2.0 * (1.0 - th * th / 12.0),
            -w * t2 * t / 3.0,
            t2 / 2.0 * (1.0 - th * th / 4.0),
        )
    } else {
        (
            sn / w,
            (1.0 - cs) / w,
            (t * cs * w - sn) / (w * w),
            (t * sn * w - (1.0 - cs)) / (w * w),
        )
    };
    x[CX] += s * vx - c * vy;
    x[CY] += c * vx + s * vy;
    x[PSI] += th;
    x[VX] = cs * vx - sn * vy;
    x[VY] = sn * vx + cs * vy;
    let mut f = nalgebra::Matrix6::identity();
    f[(CX, VX)] = s;
    f[(CX, VY)] = -c;
    f[(CX, OMEGA)] = ds * vx - dc * vy;
    f[(CY, VX)] = c;
    f[(CY, VY)] = s;
    f[(CY, OMEGA)] = dc * vx + ds * vy;
    f[(PSI, OMEGA)] = t;
    f[(VX, VX)] = cs;
    f[(VX, VY)] = -sn;
    f[(VX, OMEGA)] = t * (-sn * vx - cs * vy);
    f[(VY, VX)] = sn;
    f[(VY, VY)] = cs;
    f[(VY, OMEGA)] = t * (cs * vx - sn * vy);
    f
}

/// P ← (P + Pᵀ)/2.
pub(crate) fn symmetrize(p: &mut DMatrix<f64>) {
    let n = p.nrows();
    for j in 0..n {
        for i in (j + 1)..n {
            let v = 0.5 * (p[(i, j)] + p[(j, i)]);
            p[(i, j)] = v;
            p[(j, i)] = v;
        }
    }
}

pub(crate) fn check_dims(estimate: &Estimate, dim: usize) -> Result<(), TrackError> {
    if estimate.x.len() != dim || estimate.p.nrows() != dim || estimate.p.ncols() != dim {
        return Err(TrackError::StateSize {
            expected: dim,
            got: estimate.x.len(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(vx: f64, vy: f64, w: f64) -> DVector<f64> {
        DVector::from_vec(vec![1.0, 2.0, 0.3, vx, vy, w])
    }

    #[test]
    fn coordinated_turn_jacobian_matches_finite_differences() {
        for (w, t) in [(0.6, 0.23), (-1.1, 0.033), (1e-7, 0.2), (0.0, 0.1)] {
            let x0 = state(0.15, -0.1, w);
            let f = coordinated_turn(&mut x0.clone(), t);
            for k in 0..6 {
                let h = 1e-6;
                let (mut up, mut dn) = (x0.clone(), x0.clone());
                up[k] += h;
                dn[k] -= h;
                coordinated_turn(&mut up, t);
                coordinated_turn(&mut dn, t);
                for r in 0..6 {
                    let fd = (up[r] - dn[r]) / (2.0 * h);
                    assert!(
                        (fd - f[(r, k)]).abs() < 1e-7,
                        "w {w} t {t}: F[{r},{k}] = {} vs {fd}",
                        f[(r, k)]
                    );
                }
            }
        }
    }

    #[test]
    fn coordinated_turn_drives_the_arc() {
        // 0.2 m/s on a 0.35 m radius circle (ω = 0.2 / 0.35), counter-clockwise, starting at
        // (1, 2) heading +x: after a quarter turn the centre is at (1.35, 2.35) heading +y.
        let w = 0.2 / 0.35;
        let mut x = state(0.2, 0.0, w);
        let quarter = std::f64::consts::FRAC_PI_2 / w;
        for _ in 0..10 {
            coordinated_turn(&mut x, quarter / 10.0);
        }
        assert!(
            (x[CX] - 1.35).abs() < 1e-12 && (x[CY] - 2.35).abs() < 1e-12,
            "{x}"
        );
        assert!(x[VX].abs() < 1e-12 && (x[VY] - 0.2).abs() < 1e-12);
        // ω = 0 is the constant-velocity model.
        let mut x = state(0.2, -0.1, 0.0);
        coordinated_turn(&mut x, 0.5);
        assert!((x[CX] - 1.1).abs() < 1e-15 && (x[CY] - 1.95).abs() < 1e-15);
    }
}
