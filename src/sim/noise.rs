//! Counter-based random numbers: every draw is a pure function of (seed, frame, ray, channel).
//!
//! Takes the key and gives uniforms in [0, 1) and standard normals, with no state: frames and rays
//! can be simulated in any order on any number of threads and give identical output. The hash is
//! SplitMix64's finaliser (Steele, Lea & Flood 2014) applied to a combination of the key words.

/// The draw channels: each random decision for one ray uses its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Channel {
    Range = 1,
    RangePair = 2,
    Dropout = 3,
    Hole = 4,
    Block = 5,
    Flying = 6,
    FlyingMix = 7,
}

/// A keyed stream for one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NoiseKey {
    pub seed: u64,
}

#[inline]
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl NoiseKey {
    /// 64 random bits for (frame, ray, channel).
    #[inline]
    pub fn bits(&self, frame: u64, ray: u64, channel: Channel) -> u64 {
        let h = mix(self.seed ^ mix(frame ^ mix(ray ^ mix(channel as u64))));
        mix(h)
    }

    /// A uniform in [0, 1).
    #[inline]
    pub fn uniform(&self, frame: u64, ray: u64, channel: Channel) -> f64 {
        (self.bits(frame, ray, channel) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal (Box–Muller on two keyed uniforms).
    #[inline]
    pub fn normal(&self, frame: u64, ray: u64) -> f64 {
        let u1 = 1.0 - self.uniform(frame, ray, Channel::Range); // (0, 1]
        let u2 = self.uniform(frame, ray, Channel::RangePair);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normals_have_unit_variance_and_keys_differ() {
        let k = NoiseKey { seed: 7 };
        let n = 200_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for i in 0..n {
            let x = k.normal(3, i);
            s += x;
            s2 += x * x;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(
            mean.abs() < 0.01 && (var - 1.0).abs() < 0.02,
            "{mean} {var}"
        );
        assert_ne!(k.bits(0, 0, Channel::Range), k.bits(1, 0, Channel::Range));
        assert_ne!(k.bits(0, 0, Channel::Range), k.bits(0, 1, Channel::Range));
        assert_ne!(
            k.bits(0, 0, Channel::Range),
            NoiseKey { seed: 8 }.bits(0, 0, Channel::Range)
        );
        let u = k.uniform(1, 2, Channel::Hole);
        assert!((0.0..1.0).contains(&u));
    }
}
