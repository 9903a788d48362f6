//! Counter-based random numbers: every draw is a pure function of (seed, frame, ray, channel).
//!
//! Takes the key and gives uniforms in [0, 1) and standard normals, with no state: frames and rays
//! can be simulated in any order on any number of threads and give identical output. The hash is
//! SplitMix64 (Steele, Lea & Flood 2014), normals by Acklam's inverse normal CDF: a frame's stream starts at a hashed (seed, frame), ray `i`
//! takes that stream's `i`-th output, and each channel of a ray hashes that once more.

/// The draw channels: each random decision for one ray uses its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Channel {
    Range = 1,
    Dropout = 2,
    Hole = 3,
    Block = 4,
    Flying = 5,
    FlyingMix = 6,
}

const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64's output function (a bijective finaliser).
#[inline]
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[inline]
fn to_unit(bits: u64) -> f64 {
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// The key of a run's noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NoiseKey {
    pub seed: u64,
}

/// The noise stream of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameNoise {
    base: u64,
}

/// The draws of one ray in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RayNoise {
    state: u64,
}

impl NoiseKey {
    /// The stream of frame `frame`.
    #[inline]
    pub fn frame(&self, frame: u64) -> FrameNoise {
        FrameNoise {
            base: mix(mix(self.seed.wrapping_add(GAMMA)) ^ frame.wrapping_mul(GAMMA)),
        }
    }
}

impl FrameNoise {
    /// The draws of ray `ray`.
    #[inline]
    pub fn ray(&self, ray: u64) -> RayNoise {
        RayNoise {
            state: mix(self
                .base
                .wrapping_add(ray.wrapping_add(1).wrapping_mul(GAMMA))),
        }
    }
}

impl RayNoise {
    /// 64 random bits of `channel`.
    #[inline]
    pub fn bits(&self, channel: Channel) -> u64 {
        mix(self
            .state
            .wrapping_add((channel as u64).wrapping_mul(GAMMA)))
    }

    /// A uniform in [0, 1).
    #[inline]
    pub fn uniform(&self, channel: Channel) -> f64 {
        to_unit(self.bits(channel))
    }

    /// A standard normal: the inverse normal CDF of one keyed uniform (Acklam's rational
    /// approximation, relative error < 1.2e-9; no logarithm outside the 5 % tails).
    #[inline]
    pub fn normal(&self) -> f64 {
        // A uniform in the open interval (0, 1).
        let u = ((self.bits(Channel::Range) >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64);
        inverse_normal_cdf(u)
    }
}

/// Φ⁻¹(p) for p in (0, 1) (P. J. Acklam's algorithm).
#[inline]
pub fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: f64 = 0.02425;
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < P_LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - P_LOW {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normals_have_unit_variance_and_keys_differ() {
        let k = NoiseKey { seed: 7 };
        let f = k.frame(3);
        let n = 200_000;
        let (mut s, mut s2, mut s4) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let x = f.ray(i).normal();
            s += x;
            s2 += x * x;
            s4 += x * x * x * x;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        let kurt = s4 / n as f64 / (var * var);
        assert!(
            mean.abs() < 0.01 && (var - 1.0).abs() < 0.02,
            "{mean} {var}"
        );
        assert!((kurt - 3.0).abs() < 0.1, "{kurt}");
        // Known quantiles.
        for (p, z) in [
            (0.5, 0.0),
            (0.975, 1.959_963_984_540_054),
            (0.01, -2.326_347_874_040_841),
            (1e-6, -4.753_424_308_822_899),
        ] {
            assert!(
                (inverse_normal_cdf(p) - z).abs() < 1e-8 * z.abs().max(1.0),
                "{p}"
            );
        }
        let b = |seed: u64, frame: u64, ray: u64| {
            NoiseKey { seed }.frame(frame).ray(ray).bits(Channel::Range)
        };
        assert_ne!(b(0, 0, 0), b(0, 1, 0));
        assert_ne!(b(0, 0, 0), b(0, 0, 1));
        assert_ne!(b(0, 0, 0), b(1, 0, 0));
        let r = k.frame(1).ray(2);
        assert_ne!(r.bits(Channel::Hole), r.bits(Channel::Dropout));
        assert!((0.0..1.0).contains(&r.uniform(Channel::Hole)));
        // Uniforms are uniform: the mean of many is 1/2.
        let m: f64 = (0..100_000)
            .map(|i| f.ray(i).uniform(Channel::Dropout))
            .sum::<f64>()
            / 1e5;
        assert!((m - 0.5).abs() < 0.005, "{m}");
    }
}
