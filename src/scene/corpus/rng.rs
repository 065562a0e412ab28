//! The corpus's random stream: SplitMix64, written out here.
//!
//! No crate in the dependency tree provides a seeded generator, and this one is eight lines: a
//! 64-bit counter stepped by the golden-ratio increment and passed through a fixed mixing
//! function. Its stream is defined by those lines alone, so no dependency upgrade can change a
//! scene. Every conversion to a float is exact integer-to-float arithmetic on 24-bit values,
//! and everything derived from it uses `+ - * /` and `sqrt` only (correctly rounded by
//! IEEE 754 on every platform), never `sin`, `cos` or `exp`, whose last bit differs between
//! math libraries.

use glam::{DQuat, Vec2};

/// SplitMix64 (Steele, Lea and Flood 2014, as in `java.util.SplittableRandom`).
#[derive(Clone, Debug)]
pub(crate) struct Rng {
    state: u64,
}

const GOLDEN_GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;

/// SplitMix64's output function: a bijective 64-bit mix with full avalanche.
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl Rng {
    /// The stream of scene `seed` of the generator called `stream`: the name is folded in so
    /// that two families given the same seed draw unrelated numbers.
    pub fn new(stream: &str, seed: u64) -> Self {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for &b in stream.as_bytes() {
            h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
        Self {
            state: mix64(h) ^ mix64(seed.wrapping_add(GOLDEN_GAMMA)),
        }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN_GAMMA);
        mix64(self.state)
    }

    /// Uniform in [0, 1), a multiple of 2^-24 (exact in f32).
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / 16_777_216.0
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform integer in 0..n (n > 0). Multiply-shift: the bias is below 2^-32 for the small
    /// n used here, and the result does not depend on a rejection loop.
    pub fn below(&mut self, n: u32) -> u32 {
        (((self.next_u64() >> 32) * n as u64) >> 32) as u32
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f32) -> bool {
        self.unit() < p
    }

    /// A uniformly distributed unit vector in the plane, by rejection from the square (no
    /// trigonometry).
    pub fn unit_circle(&mut self) -> Vec2 {
        loop {
            let v = Vec2::new(self.range(-1.0, 1.0), self.range(-1.0, 1.0));
            let len2 = v.length_squared();
            if (0.0625..=1.0).contains(&len2) {
                return v / len2.sqrt();
            }
        }
    }

    /// A uniformly distributed rotation: a unit quaternion by rejection from the 4-cube
    /// (directions in the 4-ball are uniform on its sphere, and unit quaternions uniform on
    /// the 3-sphere are uniform rotations).
    pub fn rotation(&mut self) -> DQuat {
        loop {
            let q = [(); 4].map(|_| self.range(-1.0, 1.0) as f64);
            let len2: f64 = q.iter().map(|c| c * c).sum();
            if (0.0625..=1.0).contains(&len2) {
                let s = 1.0 / len2.sqrt();
                return DQuat::from_xyzw(q[0] * s, q[1] * s, q[2] * s, q[3] * s);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first outputs of SplitMix64 from state 0 are published (e.g. in the reference
    /// implementation's test vectors); matching them pins the algorithm itself.
    #[test]
    fn splitmix64_matches_its_published_stream() {
        let mut r = Rng { state: 0 };
        assert_eq!(r.next_u64(), 0xe220_a839_7b1d_cdaf);
        assert_eq!(r.next_u64(), 0x6e78_9e6a_a1b9_65f4);
        assert_eq!(r.next_u64(), 0x06c4_5d18_8009_454f);
    }

    #[test]
    fn streams_differ_by_name_and_seed_and_repeat_exactly() {
        let first = |name: &str, seed| Rng::new(name, seed).next_u64();
        assert_ne!(first("clutter", 1), first("clutter", 2));
        assert_ne!(first("clutter", 1), first("terrain", 1));
        assert_eq!(first("clutter", 1), first("clutter", 1));
    }

    #[test]
    fn derived_values_stay_in_their_ranges() {
        let mut r = Rng::new("test", 7);
        for _ in 0..1000 {
            let u = r.unit();
            assert!((0.0..1.0).contains(&u));
            assert!(r.below(5) < 5);
            let c = r.unit_circle();
            assert!((c.length() - 1.0).abs() < 1e-6);
            assert!((r.rotation().length() - 1.0).abs() < 1e-12);
        }
    }
}
