//! Counter-based noise for pairwise thermostats.
//!
//! The random force of DPD needs one number θ_ij = θ_ji per pair and step, of zero mean and unit variance.
//! As in HOOMD-blue, it is a hash of a key and a counter rather than a draw from a stream: the key mixes the run's
//! seed with the step, the counter is (min id, max id). The number is therefore symmetric in the pair and
//! independent of thread count, evaluation order and particle order (MODEL.md, "(choice)").
//!
//! θ, drawn for every pair slot of every step, hashes in 32-bit words: two rounds of Wellons' `lowbias32` mixer
//! (a bijection of 32 bits, two multiplies), the first on the lower id and half of the key, the second on that,
//! the higher id and the key's other half. AVX2 multiplies 32-bit lanes in one instruction but has no 64-bit
//! multiply, so this costs a fraction of a 64-bit hash in the vectorised force loop (there each 64-bit multiply
//! is three 32-bit ones and their shifts and adds, in a dependent chain), and its 32 bits convert to a double in
//! one instruction. Flipping any bit of either id or the key flips each bit of the result with probability ½,
//! and pairs related by their ids get unrelated numbers (the tests below). θ is uniform on (−√3, √3) (unit
//! variance), as in Groot & Warren (1997), who found a uniform distribution works as well as a Gaussian one for
//! DPD and is much cheaper.
//!
//! The Gaussian numbers of the splitting integrator and the walls, drawn far less often, take 64 bits from two
//! rounds of the SplitMix64 finaliser (Steele, Lea & Flood 2014) instead.

/// The noise of one step of one run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PairNoise {
    key: u64,
}

const GOLDEN: u64 = 0x9e37_79b9_7f4a_7c15;

#[inline(always)]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Wellons' `lowbias32` (hash-prospector): a bijection on 32 bits whose every input bit flips each output bit
/// with probability close to ½.
#[inline(always)]
fn mix32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^ (x >> 16)
}

impl PairNoise {
    pub fn for_step(seed: u64, step: u64) -> Self {
        Self {
            key: mix64(
                mix64(seed ^ GOLDEN)
                    .wrapping_add(step.wrapping_mul(GOLDEN) ^ 0x5851_f42d_4c95_7f2d),
            ),
        }
    }

    /// The counter of the unordered pair {a, b}: (max id, min id) packed into 64 bits.
    #[inline(always)]
    pub fn counter(a: u32, b: u32) -> u64 {
        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
        ((hi as u64) << 32) | lo as u64
    }

    /// 64 random bits for the pair with `counter`.
    #[inline(always)]
    pub fn bits_of(&self, counter: u64) -> u64 {
        mix64(mix64(counter ^ self.key).wrapping_add(self.key))
    }

    /// 32 random bits for the pair with `counter` (see the module's notes).
    #[inline(always)]
    fn word_of(&self, counter: u64) -> u32 {
        let (lo, hi) = (counter as u32, (counter >> 32) as u32);
        let (k0, k1) = (self.key as u32, (self.key >> 32) as u32);
        mix32(mix32(lo ^ k0) ^ hi ^ k1)
    }

    /// θ for the pair with `counter`: uniform on (−√3, √3) in 2³² equal steps centred on zero, so zero mean and
    /// unit variance (to 2⁻⁶⁴).
    #[inline(always)]
    pub fn theta_of(&self, counter: u64) -> f64 {
        const SCALE: f64 = 1.732_050_807_568_877_2 / 2_147_483_648.0;
        (self.word_of(counter) as i32 as f64 + 0.5) * SCALE
    }

    /// θ for the unordered pair {a, b}.
    #[inline(always)]
    pub fn theta(&self, a: u32, b: u32) -> f64 {
        self.theta_of(Self::counter(a, b))
    }

    /// A standard normal number for the unordered pair {a, b} (Box–Muller on the pair's 64 bits, 32 for the
    /// radius and 32 for the angle, so |g| < 6.7): for the exact friction updates of the splitting integrator,
    /// where a uniform number would be drawn as the pair's whole new relative velocity.
    #[inline(always)]
    pub fn gaussian(&self, a: u32, b: u32) -> f64 {
        const INV_2_32: f64 = 1.0 / 4_294_967_296.0;
        let bits = self.bits_of(Self::counter(a, b));
        let u1 = ((bits >> 32) as f64 + 0.5) * INV_2_32;
        let u2 = (bits & 0xffff_ffff) as f64 * INV_2_32;
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symmetric_in_the_pair_and_fresh_each_step() {
        let n = PairNoise::for_step(42, 7);
        assert_eq!(n.theta(3, 99), n.theta(99, 3));
        assert_ne!(n.theta(3, 99), PairNoise::for_step(42, 8).theta(3, 99));
        assert_ne!(n.theta(3, 99), PairNoise::for_step(43, 7).theta(3, 99));
        assert_ne!(n.theta(3, 99), n.theta(3, 100));
    }

    // From an independent implementation of the key and the hash (Python integers, 2026-12-18).
    const GOLDEN_THETA: f64 = 0.7012681482358676;

    #[test]
    fn golden_value() {
        // Pins the generator: a change here changes every trajectory, and must be deliberate.
        let t = PairNoise::for_step(4928459, 1000).theta(17, 4242);
        assert_eq!(t, GOLDEN_THETA);
    }

    #[test]
    fn every_input_bit_flips_every_output_bit_half_the_time() {
        // For each of the 128 input bits (lower id, higher id, key) and each of the 32 output bits, the fraction of
        // 40 000 random inputs whose output bit flips when that input bit does. Each fraction has a sampling
        // error of 0.5/√40 000 = 0.0025; 0.015 is 6σ, which none of the 4 096 fractions should pass by chance
        // (p ≈ 10⁻⁵ in all). It measures the mixing only: a hash of the ids' xor mixes as well and gives the pairs
        // {a, b} and {a ^ x, b ^ x} one number, which the next test catches.
        let samples = 40_000u64;
        let word =
            |key: u64, lo: u32, hi: u32| PairNoise { key }.word_of(((hi as u64) << 32) | lo as u64);
        let mut worst = (0.0f64, 0, 0);
        for bit in 0..128 {
            let mut flips = [0u32; 32];
            for s in 0..samples {
                let r = mix64(s ^ 0x1234_5678);
                let (key, lo, hi) = (mix64(r), r as u32, (r >> 32) as u32);
                let (mut key2, mut lo2, mut hi2) = (key, lo, hi);
                match bit {
                    0..32 => lo2 ^= 1 << bit,
                    32..64 => hi2 ^= 1 << (bit - 32),
                    _ => key2 ^= 1 << (bit - 64),
                }
                let d = word(key, lo, hi) ^ word(key2, lo2, hi2);
                for (b, f) in flips.iter_mut().enumerate() {
                    *f += (d >> b) & 1;
                }
            }
            for (b, &f) in flips.iter().enumerate() {
                let dev = (f as f64 / samples as f64 - 0.5).abs();
                if dev > worst.0 {
                    worst = (dev, bit, b);
                }
            }
        }
        assert!(
            worst.0 < 0.015,
            "input bit {} flips output bit {} with probability off ½ by {}",
            worst.1,
            worst.2,
            worst.0
        );
        eprintln!(
            "worst avalanche deviation {:.4} (input bit {}, output bit {})",
            worst.0, worst.1, worst.2
        );
    }

    #[test]
    fn the_gaussian_numbers_have_the_moments_of_a_standard_normal() {
        // 10^6 samples: standard errors 1e-3 (mean), 1.4e-3 (variance), 2.4e-3 (skewness E g³), 7e-3 (E g⁴ = 3).
        let n0 = PairNoise::for_step(9, 3);
        let samples = 1_000_000u32;
        let (mut s1, mut s2, mut s3, mut s4) = (0.0, 0.0, 0.0, 0.0);
        for k in 0..samples {
            let g = n0.gaussian(k % 1000, 1000 + k / 1000);
            assert_eq!(g, n0.gaussian(1000 + k / 1000, k % 1000));
            s1 += g;
            s2 += g * g;
            s3 += g * g * g;
            s4 += g * g * g * g;
        }
        let n = samples as f64;
        assert!((s1 / n).abs() < 5e-3, "mean {}", s1 / n);
        assert!((s2 / n - 1.0).abs() < 7e-3, "variance {}", s2 / n);
        assert!((s3 / n).abs() < 1.2e-2, "third moment {}", s3 / n);
        assert!((s4 / n - 3.0).abs() < 3.5e-2, "fourth moment {}", s4 / n);
    }

    #[test]
    fn moments_and_correlations_are_those_of_unit_uniform_noise() {
        // 10^6 samples: the standard error of the mean is 1e-3 and of the variance about 0.9e-3; 5σ bounds.
        let samples = 1_000_000u32;
        let (mut s1, mut s2, mut s4, mut lag_pair, mut lag_step) = (0.0, 0.0, 0.0, 0.0, 0.0);
        // And pairs related by a pattern of their ids: both ids xor 1, and both plus 1.
        let (mut lag_xor, mut lag_diagonal) = (0.0, 0.0);
        let (n0, n1) = (PairNoise::for_step(1, 0), PairNoise::for_step(1, 1));
        let mut prev = 0.0;
        for k in 0..samples {
            let (a, b) = (k % 1000, 1000 + k / 1000);
            let t = n0.theta(a, b);
            assert!(t.abs() < 1.7320508076);
            s1 += t;
            s2 += t * t;
            s4 += t * t * t * t;
            lag_pair += t * prev;
            lag_step += t * n1.theta(a, b);
            lag_xor += t * n0.theta(a ^ 1, b ^ 1);
            lag_diagonal += t * n0.theta(a + 1, b + 1);
            prev = t;
        }
        let n = samples as f64;
        assert!((s1 / n).abs() < 5e-3, "mean {}", s1 / n);
        assert!((s2 / n - 1.0).abs() < 5e-3, "variance {}", s2 / n);
        // Fourth moment of a unit-variance uniform is 9/5.
        assert!((s4 / n - 1.8).abs() < 1e-2, "fourth moment {}", s4 / n);
        for (what, lag) in [
            ("consecutive pairs", lag_pair),
            ("consecutive steps", lag_step),
            ("{a, b} and {a ^ 1, b ^ 1}", lag_xor),
            ("{a, b} and {a + 1, b + 1}", lag_diagonal),
        ] {
            assert!((lag / n).abs() < 5e-3, "correlation of {what} {}", lag / n);
        }
    }
}
