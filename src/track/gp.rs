//! The Gaussian process on the circle that carries the star-convex extent (`docs/tracker.md`, "GP on
//! the circle"; Wahlström & Özkan 2015).
//!
//! Takes the kernel hyperparameters and the prior contour; gives k(θ, θ'), its derivative (exact, or
//! the reference code's), K⁻¹ = (K(Θ,Θ) + σ_n² I)⁻¹ precomputed once by Cholesky, the interpolation
//! row H_f(θ) = k(θ,Θ) K⁻¹, its variance R_f(θ), and the prior mean m(θ), m'(θ) for a circle or a
//! rectangle.

use std::f64::consts::TAU;

use nalgebra::{DMatrix, DVector};

use super::TrackError;
use crate::config::KernelDerivative;

/// The prior contour m(θ) in the body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MeanShape {
    /// m = 0 (the `zero` variant).
    Zero,
    /// m(θ) = r₀.
    Circle { radius_m: f64 },
    /// m(θ) = min((L/2)/|cos θ|, (W/2)/|sin θ|), length L along body x.
    Rectangle { length_m: f64, width_m: f64 },
}

impl MeanShape {
    /// m(θ).
    #[inline]
    pub fn radius(&self, theta: f64) -> f64 {
        self.radius_cs(theta.cos(), theta.sin()).0
    }

    /// m'(θ) = dm/dθ (one-sided at a rectangle's corners).
    #[inline]
    pub fn radius_derivative(&self, theta: f64) -> f64 {
        self.radius_cs(theta.cos(), theta.sin()).1
    }

    /// (m, m') from cos θ and sin θ.
    #[inline]
    pub fn radius_cs(&self, cos_t: f64, sin_t: f64) -> (f64, f64) {
        match *self {
            MeanShape::Zero => (0.0, 0.0),
            MeanShape::Circle { radius_m } => (radius_m, 0.0),
            MeanShape::Rectangle { length_m, width_m } => {
                let (a, b) = (length_m / 2.0, width_m / 2.0);
                let (ac, as_) = (cos_t.abs(), sin_t.abs());
                // Front/back face when a/|cos| ≤ b/|sin|, written without division.
                if a * as_ <= b * ac {
                    let m = a / ac;
                    (m, m * sin_t / cos_t)
                } else {
                    let m = b / as_;
                    (m, -m * cos_t / sin_t)
                }
            }
        }
    }

    /// A representative radius: the mean of m over `n` angles (r₀ of a circle).
    pub fn mean_radius(&self, n: usize) -> f64 {
        let n = n.max(1);
        (0..n)
            .map(|i| self.radius(TAU * i as f64 / n as f64))
            .sum::<f64>()
            / n as f64
    }
}

/// The GP extent model: kernel, test angles, K⁻¹ and the mean.
#[derive(Debug, Clone)]
pub struct Gp {
    sigma_f2: f64,
    sigma_r2: f64,
    inv_l2: f64,
    derivative: KernelDerivative,
    /// Test angles θ_i = 2π i / N, with their cosines and sines.
    theta: Vec<f64>,
    cos_theta: Vec<f64>,
    sin_theta: Vec<f64>,
    /// K(Θ,Θ) without the nugget: the prior covariance of f.
    k_prior: DMatrix<f64>,
    /// (K(Θ,Θ) + σ_n² I)⁻¹.
    k_inv: DMatrix<f64>,
    mean: MeanShape,
    /// m(Θ).
    mean_theta: DVector<f64>,
}

impl Gp {
    /// Builds the model for N test angles; fails when K(Θ,Θ) + σ_n² I is not positive definite.
    pub fn new(
        n: usize,
        sigma_f_m: f64,
        sigma_r_m: f64,
        sigma_n_m: f64,
        length_scale_rad: f64,
        derivative: KernelDerivative,
        mean: MeanShape,
    ) -> Result<Self, TrackError> {
        let theta: Vec<f64> = (0..n).map(|i| TAU * i as f64 / n as f64).collect();
        let mut gp = Self {
            sigma_f2: sigma_f_m * sigma_f_m,
            sigma_r2: sigma_r_m * sigma_r_m,
            inv_l2: 1.0 / (length_scale_rad * length_scale_rad),
            derivative,
            cos_theta: theta.iter().map(|t| t.cos()).collect(),
            sin_theta: theta.iter().map(|t| t.sin()).collect(),
            theta,
            k_prior: DMatrix::zeros(n, n),
            k_inv: DMatrix::zeros(n, n),
            mean,
            mean_theta: DVector::zeros(n),
        };
        gp.k_prior = DMatrix::from_fn(n, n, |i, j| gp.kernel(gp.theta[i] - gp.theta[j]));
        let mut k_nugget = gp.k_prior.clone();
        for i in 0..n {
            k_nugget[(i, i)] += sigma_n_m * sigma_n_m;
        }
        gp.k_inv = k_nugget
            .cholesky()
            .ok_or(TrackError::NotPositiveDefinite {
                what: "GP kernel matrix K(Θ,Θ) + σ_n² I",
            })?
            .inverse();
        gp.mean_theta = DVector::from_iterator(n, gp.theta.iter().map(|&t| mean.radius(t)));
        Ok(gp)
    }

    /// N, the number of test angles.
    pub fn len(&self) -> usize {
        self.theta.len()
    }

    /// True when there are no test angles (never, for a validated config).
    pub fn is_empty(&self) -> bool {
        self.theta.is_empty()
    }

    /// The test angles Θ.
    pub fn test_angles(&self) -> &[f64] {
        &self.theta
    }

    /// k(θ, θ') as a function of Δ = θ − θ'.
    #[inline]
    pub fn kernel(&self, delta: f64) -> f64 {
        let s = (delta / 2.0).sin();
        self.sigma_f2 * (-2.0 * s * s * self.inv_l2).exp() + self.sigma_r2
    }

    /// ∂k(θ, θ')/∂θ as a function of Δ = θ − θ' (exact, or the reference code's).
    #[inline]
    pub fn kernel_derivative(&self, delta: f64) -> f64 {
        let s = (delta / 2.0).sin();
        let e = self.sigma_f2 * (-2.0 * s * s * self.inv_l2).exp();
        let k = match self.derivative {
            KernelDerivative::Exact => e,
            KernelDerivative::Reference => e + self.sigma_r2,
        };
        -self.inv_l2 * delta.sin() * k
    }

    /// k(θ, Θ) and ∂k(θ, Θ)/∂θ into `k` and `dk` (length N), from cos θ and sin θ (no trigonometric
    /// calls but one exp per test angle).
    #[inline]
    pub fn kernel_rows(&self, cos_t: f64, sin_t: f64, k: &mut [f64], dk: &mut [f64]) {
        let ref_extra = match self.derivative {
            KernelDerivative::Exact => 0.0,
            KernelDerivative::Reference => self.sigma_r2,
        };
        let n = self.theta.len();
        for (((ki, dki), ci), si) in k[..n]
            .iter_mut()
            .zip(&mut dk[..n])
            .zip(&self.cos_theta)
            .zip(&self.sin_theta)
        {
            // cos(θ − θ_i), sin(θ − θ_i); 2 sin²(Δ/2) = 1 − cos Δ.
            let cos_d = cos_t * ci + sin_t * si;
            let sin_d = sin_t * ci - cos_t * si;
            let e = self.sigma_f2 * ((cos_d - 1.0) * self.inv_l2).exp();
            *ki = e + self.sigma_r2;
            *dki = -self.inv_l2 * sin_d * (e + ref_extra);
        }
    }

    /// k(θ, θ) = σ_f² + σ_r².
    #[inline]
    pub fn prior_variance(&self) -> f64 {
        self.sigma_f2 + self.sigma_r2
    }

    /// K(Θ,Θ) without the nugget (the prior covariance of f).
    pub fn k_prior(&self) -> &DMatrix<f64> {
        &self.k_prior
    }

    /// (K(Θ,Θ) + σ_n² I)⁻¹.
    pub fn k_inv(&self) -> &DMatrix<f64> {
        &self.k_inv
    }

    /// The mean shape m.
    pub fn mean(&self) -> &MeanShape {
        &self.mean
    }

    /// m(Θ).
    pub fn mean_theta(&self) -> &DVector<f64> {
        &self.mean_theta
    }

    /// H_f(θ) = k(θ,Θ) K⁻¹ (allocating; the filter uses [`Gp::kernel_rows`] and its own buffers).
    pub fn h_f(&self, theta: f64) -> DVector<f64> {
        let n = self.len();
        let k = DVector::from_fn(n, |i, _| self.kernel(theta - self.theta[i]));
        self.k_inv.tr_mul(&k)
    }

    /// R_f(θ) = k(θ,θ) − k(θ,Θ) K⁻¹ k(Θ,θ).
    pub fn r_f(&self, theta: f64) -> f64 {
        let n = self.len();
        let k = DVector::from_fn(n, |i, _| self.kernel(theta - self.theta[i]));
        self.prior_variance() - (self.k_inv.tr_mul(&k)).dot(&k)
    }

    /// The radius r(θ) = m(θ) + H_f(θ)(f − m(Θ)) of extent `f`.
    pub fn radius(&self, theta: f64, f: &[f64]) -> f64 {
        let h = self.h_f(theta);
        let mut r = self.mean.radius(theta);
        for i in 0..self.len() {
            r += h[i] * (f[i] - self.mean_theta[i]);
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn paper(derivative: KernelDerivative, mean: MeanShape) -> Gp {
        Gp::new(10, 0.01, 0.005, 0.001, PI / 6.0, derivative, mean).unwrap()
    }

    #[test]
    fn kernel_is_periodic_with_the_offset() {
        let gp = paper(KernelDerivative::Exact, MeanShape::Zero);
        assert!((gp.kernel(0.0) - (1e-4 + 25e-6)).abs() < 1e-15);
        assert!((gp.kernel(0.7) - gp.kernel(0.7 + TAU)).abs() < 1e-15);
        // Far apart, only σ_r² and the periodic tail remain.
        let far = 1e-4 * (-2.0 / (PI / 6.0f64).powi(2)).exp() + 25e-6;
        assert!((gp.kernel(PI) - far).abs() < 1e-15);
    }

    #[test]
    fn derivatives_match_central_differences() {
        let e = 1e-6;
        for derivative in [KernelDerivative::Exact, KernelDerivative::Reference] {
            let gp = paper(derivative, MeanShape::Zero);
            for d in [-2.9, -1.0, -0.1, 0.0, 0.3, 1.7, 3.0] {
                let fd = (gp.kernel(d + e) - gp.kernel(d - e)) / (2.0 * e);
                let extra = match derivative {
                    KernelDerivative::Exact => 0.0,
                    KernelDerivative::Reference => -(25e-6) * (6.0 / PI).powi(2) * f64::sin(d),
                };
                assert!(
                    (gp.kernel_derivative(d) - extra - fd).abs() < 1e-10,
                    "{derivative:?} {d}"
                );
            }
        }
        let rect = MeanShape::Rectangle {
            length_m: 0.4,
            width_m: 0.3,
        };
        for t in [0.1, 0.5, 1.2, 2.0, 2.8, 3.5, 4.4, 5.0, 6.0] {
            let fd = (rect.radius(t + e) - rect.radius(t - e)) / (2.0 * e);
            assert!((rect.radius_derivative(t) - fd).abs() < 1e-6, "{t}");
        }
        assert!((rect.radius(0.0) - 0.2).abs() < 1e-15);
        assert!((rect.radius(PI / 2.0) - 0.15).abs() < 1e-12);
    }

    #[test]
    fn kernel_rows_agree_with_the_direct_formulas() {
        for derivative in [KernelDerivative::Exact, KernelDerivative::Reference] {
            let gp = paper(derivative, MeanShape::Zero);
            let (mut k, mut dk) = (vec![0.0; 10], vec![0.0; 10]);
            let t: f64 = 2.345;
            gp.kernel_rows(t.cos(), t.sin(), &mut k, &mut dk);
            for i in 0..10 {
                let d = t - gp.test_angles()[i];
                assert!((k[i] - gp.kernel(d)).abs() < 1e-15);
                assert!((dk[i] - gp.kernel_derivative(d)).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn interpolation_reproduces_the_test_angles() {
        let gp = paper(
            KernelDerivative::Exact,
            MeanShape::Circle { radius_m: 0.17 },
        );
        // At a test angle, H_f ≈ e_i (up to the nugget) and R_f ≈ small.
        let h = gp.h_f(gp.test_angles()[3]);
        assert!((h[3] - 1.0).abs() < 0.03 && h[3] < 1.0, "{h}");
        assert!(gp.r_f(gp.test_angles()[3]) < 2e-6);
        assert!(gp.r_f(0.3) > gp.r_f(0.0));
        // The mean contour is reproduced exactly.
        let f: Vec<f64> = vec![0.17; 10];
        assert!((gp.radius(1.234, &f) - 0.17).abs() < 1e-15);
    }
}
