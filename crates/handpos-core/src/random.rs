//! Seeded random streams, for the parts of a run that are random (a drifting current, noisy
//! navigation), so that a run is reproducible: the same seed gives the same run, bit for bit,
//! on any thread count (each part and each run of a sweep draws from its own stream).
//!
//! The generator is xoshiro256++ (Blackman and Vigna): fast, 256 bits of state, and portable
//! (its output is fixed by its definition, unlike `StdRng`). It is written out here rather
//! than taken from `rand_xoshiro`, whose state cannot be read without its `serde` feature
//! (which turns on serde's `std`): a saved simulator must carry its streams' state. The unit
//! tests check it word for word against `rand_xoshiro`. Normal
//! deviates come from the Box-Muller transform in f64, then are rounded to the working
//! precision.

use nalgebra::ComplexField;

/// One stream of random numbers, fixed by a seed and a stream index.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(try_from = "RandomState", into = "RandomState"))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RandomStream {
    /// The xoshiro256++ state words (never all zero).
    state: [u64; 4],
    /// The second deviate of the last Box-Muller pair, not used yet.
    spare: Option<u64>,
}

/// SplitMix64 (Steele, Lea, Flood 2014), the mixer Vigna recommends for seeding xoshiro: each
/// output word depends on every bit of its input.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl RandomStream {
    /// Stream `stream` of `seed`. The four state words are SplitMix64 images of the seed and
    /// of the stream index (two each, on distinct counters), so that two (seed, stream) pairs
    /// that differ in any bit start from unrelated states; no pair gives the all-zero state
    /// that xoshiro must avoid, as a SplitMix64 word is zero for one input in 2^64 only and
    /// the four are computed from different inputs.
    pub fn new(seed: u64, stream: u64) -> Self {
        let words = [
            splitmix64(seed),
            splitmix64(seed ^ 0x5851_F42D_4C95_7F2D),
            splitmix64(stream ^ 0x2545_F491_4F6C_DD1D),
            splitmix64(stream.wrapping_add(0x1405_7B7E_F767_814F)),
        ];
        Self { state: words, spare: None }
    }

    /// The next 64 random bits: xoshiro256++ (Blackman and Vigna 2019, the reference C code
    /// `xoshiro256plusplus.c`): `rotl(s0 + s3, 23) + s0`, then the state's linear step.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.state;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// A uniform deviate in `(0, 1]` with 53 random bits (never 0, so that its logarithm is
    /// finite).
    pub fn uniform_open0(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal deviate, N(0, 1), by the Box-Muller transform:
    /// `sqrt(-2 ln u1) (cos 2 pi u2, sin 2 pi u2)` for `u1, u2` uniform, two at a time.
    pub fn standard_normal(&mut self) -> f64 {
        if let Some(bits) = self.spare.take() {
            return f64::from_bits(bits);
        }
        let radius = ComplexField::sqrt(-2.0 * ComplexField::ln(self.uniform_open0()));
        let angle = core::f64::consts::TAU * self.uniform_open0();
        let (sin, cos) = ComplexField::sin_cos(angle);
        self.spare = Some((radius * sin).to_bits());
        radius * cos
    }
}

/// A [`RandomStream`] as saved: the generator's state and the spare normal deviate (the bits
/// of an f64). Restoring refuses the all-zero state, from which xoshiro never leaves.
#[cfg(feature = "serde")]
#[derive(serde::Serialize, serde::Deserialize)]
struct RandomState {
    state: [u64; 4],
    spare: Option<u64>,
}

#[cfg(feature = "serde")]
impl From<RandomStream> for RandomState {
    fn from(r: RandomStream) -> Self {
        Self { state: r.state, spare: r.spare }
    }
}

#[cfg(feature = "serde")]
impl TryFrom<RandomState> for RandomStream {
    // A message, not `crate::error::Error`: this module is below the error module's layer.
    type Error = &'static str;
    fn try_from(r: RandomState) -> Result<Self, Self::Error> {
        if r.state == [0; 4] {
            return Err("invalid random stream state: all zero (xoshiro256++ never leaves the zero state)");
        }
        if r.spare.is_some_and(|bits| !f64::from_bits(bits).is_finite()) {
            return Err("invalid random stream spare deviate: not finite");
        }
        Ok(Self { state: r.state, spare: r.spare })
    }
}

#[cfg(test)]
mod tests {
    use super::RandomStream;
    use rand_core::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn the_generator_is_xoshiro256plusplus_word_for_word() {
        for (seed, stream) in [(0, 0), (1, 0), (0, 1), (42, 7), (u64::MAX, u64::MAX)] {
            let ours = RandomStream::new(seed, stream);
            let mut bytes = [0u8; 32];
            for (chunk, word) in bytes.chunks_exact_mut(8).zip(ours.state) {
                chunk.copy_from_slice(&word.to_le_bytes());
            }
            let mut reference = Xoshiro256PlusPlus::from_seed(bytes);
            let mut ours = ours;
            for _ in 0..10_000 {
                assert_eq!(ours.next_u64(), reference.next_u64(), "seed {seed}, stream {stream}");
            }
        }
    }
}
