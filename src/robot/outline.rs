//! A robot outline's deviation from its description, as a built robot differs from its drawing: a
//! smooth periodic function δ(θ) of the body angle added to the radius of the part that makes the
//! footprint.
//!
//! Drawn from the tracker's extent prior (docs/tracker.md, "GP on the circle"): a zero-mean GP on the
//! circle with k(θ, θ') = σ_f² exp(−2 sin²((θ − θ')/2) / l²) + σ_r². With z = 1/l²,
//! exp(−2 sin²(Δ/2)/l²) = e^{−z} e^{z cos Δ} = e^{−z} (I₀(z) + 2 Σ_{n≥1} I_n(z) cos nΔ) (the
//! generating function of the modified Bessel functions I_n), so
//!
//! ```text
//! δ(θ) = a₀ + Σ_{n=1}^{K} (a_n cos nθ + b_n sin nθ),   a₀ ~ N(0, σ_r² + σ_f² e^{−z} I₀(z)),
//!                                                      a_n, b_n ~ N(0, 2 σ_f² e^{−z} I_n(z))
//! ```
//!
//! has exactly that covariance up to the K = [`HARMONICS`] truncation, whose left-out variance
//! [`harmonic_variances`] reports (3·10⁻⁸ of σ_f² at l = π/6).

use std::f64::consts::TAU;

/// Harmonics kept in a drawn deviation.
pub const HARMONICS: usize = 12;

/// The radius deviation δ(θ) = `constant_m` + Σ_{n=1}^{K} (`cos_m[n−1]` cos nθ + `sin_m[n−1]` sin nθ),
/// in metres, θ the angle about the part's axis from its x axis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OutlineDeviation {
    pub constant_m: f64,
    pub cos_m: [f64; HARMONICS],
    pub sin_m: [f64; HARMONICS],
}

/// The prior variance of each term of a drawn deviation: `[0]` the constant's (σ_r² + σ_f² e^{−z}
/// I₀(z)), `[n]` that of a_n and of b_n; and the variance the truncation leaves out, in m². `None`
/// when a parameter is negative or not finite, or l is below 0.05 rad (z > 400, where the Bessel series
/// would need more terms than [`HARMONICS`] can carry anyway).
pub fn harmonic_variances(
    sigma_f_m: f64,
    sigma_r_m: f64,
    length_scale_rad: f64,
) -> Option<([f64; HARMONICS + 1], f64)> {
    let ok = |v: f64| v.is_finite() && v >= 0.0;
    if !(ok(sigma_f_m) && ok(sigma_r_m) && length_scale_rad.is_finite() && length_scale_rad >= 0.05)
    {
        return None;
    }
    let z = 1.0 / (length_scale_rad * length_scale_rad);
    let mut out = [0.0; HARMONICS + 1];
    let mut kept = 0.0;
    for (n, v) in out.iter_mut().enumerate() {
        let w = scaled_bessel_i(n, z);
        kept += if n == 0 { w } else { 2.0 * w };
        *v = sigma_f_m * sigma_f_m * if n == 0 { w } else { 2.0 * w };
    }
    out[0] += sigma_r_m * sigma_r_m;
    // e^{−z} (I₀ + 2 Σ_{n≥1} I_n) = 1: what the K harmonics do not carry.
    let left_out = sigma_f_m * sigma_f_m * (1.0 - kept).max(0.0);
    Some((out, left_out))
}

/// e^{−z} I_n(z) from the power series I_n(z) = Σ_k (z/2)^{2k+n} / (k! (k+n)!), summed in log-scaled
/// steps so that e^{−z} is applied to each term (no overflow for z ≤ 400).
fn scaled_bessel_i(n: usize, z: f64) -> f64 {
    let half = z / 2.0;
    // ln of the k = 0 term, (z/2)^n / n!, times e^{−z}.
    let mut ln_term = n as f64 * half.ln() - z - (1..=n).map(|i| (i as f64).ln()).sum::<f64>();
    let mut sum = 0.0;
    for k in 0..2000 {
        let term = ln_term.exp();
        sum += term;
        if k as f64 > half && term < 1e-18 * sum {
            break;
        }
        ln_term += 2.0 * half.ln() - ((k + 1) as f64).ln() - ((k + 1 + n) as f64).ln();
    }
    sum
}

impl OutlineDeviation {
    /// A deviation drawn from the GP prior with σ_f, σ_r and l (see the module docs), taking its
    /// standard normals from `normal` (2K + 1 of them, constant first). `None` for parameters
    /// [`harmonic_variances`] rejects.
    pub fn draw(
        sigma_f_m: f64,
        sigma_r_m: f64,
        length_scale_rad: f64,
        mut normal: impl FnMut() -> f64,
    ) -> Option<Self> {
        let (var, _) = harmonic_variances(sigma_f_m, sigma_r_m, length_scale_rad)?;
        let mut d = Self {
            constant_m: var[0].sqrt() * normal(),
            ..Self::default()
        };
        for n in 0..HARMONICS {
            d.cos_m[n] = var[n + 1].sqrt() * normal();
            d.sin_m[n] = var[n + 1].sqrt() * normal();
        }
        Some(d)
    }

    /// δ at the angle whose cosine and sine are `c`, `s` (cos nθ, sin nθ by the angle-addition
    /// recurrence: no trigonometric call per evaluation).
    #[inline]
    pub fn at_unit(&self, c: f64, s: f64) -> f64 {
        let (mut cn, mut sn) = (1.0, 0.0);
        let mut r = self.constant_m;
        for n in 0..HARMONICS {
            (cn, sn) = (cn * c - sn * s, sn * c + cn * s);
            r += self.cos_m[n] * cn + self.sin_m[n] * sn;
        }
        r
    }

    /// δ(θ).
    pub fn at(&self, theta_rad: f64) -> f64 {
        self.at_unit(theta_rad.cos(), theta_rad.sin())
    }

    /// An upper bound of |δ| over the circle: |a₀| + Σ √(a_n² + b_n²).
    pub fn bound_m(&self) -> f64 {
        self.constant_m.abs()
            + (0..HARMONICS)
                .map(|n| self.cos_m[n].hypot(self.sin_m[n]))
                .sum::<f64>()
    }

    /// δ sampled at `n` evenly spaced angles from 0.
    pub fn samples(&self, n: usize) -> Vec<f64> {
        (0..n).map(|i| self.at(TAU * i as f64 / n as f64)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_parameters_are_rejected() {
        assert!(harmonic_variances(f64::NAN, 0.001, 0.5).is_none());
        assert!(harmonic_variances(0.002, -0.001, 0.5).is_none());
        assert!(harmonic_variances(0.002, 0.001, 0.01).is_none());
        assert!(OutlineDeviation::draw(0.002, 0.001, 0.0, || 0.0).is_none());
    }

    #[test]
    fn zero_prior_gives_the_description() {
        let d = OutlineDeviation::draw(0.0, 0.0, 0.5, || 1.0).unwrap();
        assert_eq!(d.bound_m(), 0.0);
        assert_eq!(d.at(1.0), 0.0);
    }

    /// The terms' variances sum to the kernel: k(Δ) = Σ var_n cos nΔ, against the closed form at
    /// several Δ, for the presets' prior and a longer and a shorter length scale.
    #[test]
    fn the_harmonics_reproduce_the_kernel() {
        // The left-out fraction of σ_f²: 3·10⁻⁸ at π/6, 3·10⁻⁴ at 0.3 rad (the shortest scale
        // `sim::AsBuilt` accepts).
        for (sf, sr, l, max_left_out) in [
            (0.002, 0.001, std::f64::consts::PI / 6.0, 1e-7),
            (0.01, 0.005, 1.0, 1e-12),
            (0.002, 0.0, 0.3, 1e-3),
        ] {
            let (var, left_out) = harmonic_variances(sf, sr, l).unwrap();
            assert!(
                left_out <= max_left_out * sf * sf,
                "l {l}: left out {left_out}"
            );
            for delta in [0.0, 0.1, 0.5, 1.0, 2.0, 3.0] {
                let series: f64 = var
                    .iter()
                    .enumerate()
                    .map(|(n, v)| v * (n as f64 * delta).cos())
                    .sum();
                let s = (delta / 2.0_f64).sin();
                let kernel = sf * sf * (-2.0 * s * s / (l * l)).exp() + sr * sr;
                assert!(
                    (series - kernel).abs() <= left_out + 1e-9 * (sf * sf + sr * sr),
                    "l {l} Δ {delta}: {series} vs {kernel}"
                );
            }
        }
    }

    /// The evaluation by recurrence equals the direct sum of cosines and sines, and the bound holds.
    #[test]
    fn evaluation_matches_the_direct_sum_and_the_bound() {
        let mut k = 0u32;
        let d = OutlineDeviation::draw(0.002, 0.001, 0.5, || {
            k += 1;
            ((k * 7919) % 13) as f64 / 6.0 - 1.0
        })
        .unwrap();
        for theta in [0.0, 0.3, 1.7, 3.1, 4.4, 6.0] {
            let direct: f64 = d.constant_m
                + (0..HARMONICS)
                    .map(|n| {
                        let a = (n + 1) as f64 * theta;
                        d.cos_m[n] * a.cos() + d.sin_m[n] * a.sin()
                    })
                    .sum::<f64>();
            assert!((d.at(theta) - direct).abs() < 1e-15, "{theta}");
            assert!(d.at(theta).abs() <= d.bound_m());
        }
        assert_eq!(d.samples(4).len(), 4);
    }
}
