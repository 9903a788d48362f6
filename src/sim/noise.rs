//! Counter-based random numbers: every draw is a pure function of (seed, frame, ray, channel).
//!
//! Takes the key and gives uniforms in [0, 1) and standard normals, with no state: frames and rays
//! can be simulated in any order on any number of threads and give identical output. The hash is
//! SplitMix64 (Steele, Lea & Flood 2014): a frame's stream starts at a hashed (seed, frame), ray `i`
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

    /// A standard normal: Box–Muller on the two 32-bit halves of one draw.
    #[inline]
    pub fn normal(&self) -> f64 {
        self.normal_pair().0
    }

    /// Two independent standard normals (both Box–Muller outputs of one draw), for callers that
    /// share one draw between two rays.
    #[inline]
    pub fn normal_pair(&self) -> (f64, f64) {
        let b = self.bits(Channel::Range);
        let u1 = ((b >> 32) as f64 + 1.0) * (1.0 / 4_294_967_296.0); // (0, 1]
        let u2 = (b & 0xFFFF_FFFF) as f64 * (1.0 / 4_294_967_296.0);
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        (r * c, r * s)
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
        // The pair's second output is a normal too, uncorrelated with the first.
        let (mut t2, mut c) = (0.0, 0.0);
        for i in 0..n {
            let (a, b) = f.ray(i).normal_pair();
            t2 += b * b;
            c += a * b;
        }
        assert!((t2 / n as f64 - 1.0).abs() < 0.02 && (c / n as f64).abs() < 0.01);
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
