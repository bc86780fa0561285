//! Deterministic random streams.
//!
//! Every random quantity comes from a `ChaCha8Rng` derived from one `u64` seed and a
//! [`Stream`] id, so that changing how one subsystem draws never moves the others, and
//! results are bit-identical across runs, processes, platforms and thread counts.

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

/// One independent random stream per subsystem.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// The shadowing field xi(q) of the ground truth.
    Field = 1,
    /// The multipath term omega(q) of the ground truth.
    Multipath = 2,
    /// Positions of the prior measurements known at t = 0.
    Prior = 3,
    /// Target initial state and process noise zeta.
    Target = 4,
    /// Sensing noise v.
    Sensing = 5,
    /// Robot start position and other episode-level draws.
    Episode = 6,
}

/// The generator for `(seed, stream)`: a 256-bit ChaCha key mixed from both by SplitMix64.
pub fn stream(seed: u64, stream: Stream) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    let mut state = seed ^ (stream as u64).wrapping_mul(0xA076_1D64_78BD_642F);
    for chunk in key.chunks_exact_mut(8) {
        chunk.copy_from_slice(&splitmix64(&mut state).to_le_bytes());
    }
    ChaCha8Rng::from_seed(key)
}

/// The generator of robot `robot` of a team for `(seed, stream)`: robot 0's is
/// [`stream`]`(seed, stream)` itself (so a team of one draws as a single robot), robot i > 0's
/// has the robot index mixed into the key as well.
pub fn robot_stream(seed: u64, s: Stream, robot: usize) -> ChaCha8Rng {
    if robot == 0 {
        return stream(seed, s);
    }
    let mut key = [0u8; 32];
    let mut state =
        seed ^ (s as u64).wrapping_mul(0xA076_1D64_78BD_642F) ^ (robot as u64).wrapping_mul(0xE703_7ED1_A0B4_28DB);
    let _ = splitmix64(&mut state); // one extra round: robot i's key never equals another stream's
    for chunk in key.chunks_exact_mut(8) {
        chunk.copy_from_slice(&splitmix64(&mut state).to_le_bytes());
    }
    ChaCha8Rng::from_seed(key)
}

/// SplitMix64 step (Steele, Lea, Flood 2014): a bijective 64-bit mixer.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: u64 = stream(7, Stream::Field).next_u64();
        let b: u64 = stream(7, Stream::Field).next_u64();
        let c: u64 = stream(7, Stream::Multipath).next_u64();
        let d: u64 = stream(8, Stream::Field).next_u64();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
        assert_eq!(robot_stream(7, Stream::Sensing, 0).next_u64(), stream(7, Stream::Sensing).next_u64());
        let r: Vec<u64> = (0..8).map(|i| robot_stream(7, Stream::Sensing, i).next_u64()).collect();
        assert!(r.iter().enumerate().all(|(i, x)| r[..i].iter().all(|y| y != x)));
        assert_ne!(robot_stream(7, Stream::Sensing, 1).next_u64(), robot_stream(7, Stream::Episode, 1).next_u64());
    }
}
