//! The project's seeded random stream, whose position can be saved and restored.
//!
//! [`Stream`] is ChaCha12, the generator behind `rand`'s `StdRng`: seeded the same way it gives
//! the same numbers (tested below), so every figure measured with `StdRng` stands. Unlike
//! `StdRng` it tells where it is ([`position`]) and can be put back there ([`at`]): a checkpoint
//! records the positions of the streams a run draws from (the actor's exploration noise, the
//! replay's sampling, TD3's target noise), and a resumed serial run draws on exactly where the
//! stopped one would have.
use rand::SeedableRng;

/// A seeded ChaCha12 stream (`rand`'s `StdRng` algorithm).
pub type Stream = rand_chacha::ChaCha12Rng;

/// The stream seeded `seed` (as `StdRng::seed_from_u64(seed)`).
pub fn seeded(seed: u64) -> Stream {
    Stream::seed_from_u64(seed)
}

/// Where `stream` stands: 32-bit words drawn since it was seeded.
pub fn position(stream: &Stream) -> u128 {
    stream.get_word_pos()
}

/// The stream seeded `seed`, moved on to `position` (as if that many words had been drawn).
pub fn at(seed: u64, position: u128) -> Stream {
    let mut s = seeded(seed);
    s.set_word_pos(position);
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;
    use rand::rngs::StdRng;

    #[test]
    fn a_stream_draws_what_std_rng_draws() {
        let (mut a, mut b) = (seeded(42), StdRng::seed_from_u64(42));
        for _ in 0..1000 {
            assert_eq!(a.random::<u64>(), b.random::<u64>());
            assert_eq!(a.random::<f32>(), b.random::<f32>());
            assert_eq!(a.random_range(0..77usize), b.random_range(0..77usize));
        }
    }

    #[test]
    fn a_stream_put_back_at_its_position_draws_on_the_same() {
        let mut a = seeded(7);
        // Odd counts of 32-bit and 64-bit draws, across ChaCha's 64-word blocks.
        for i in 0..333 {
            if i % 3 == 0 {
                let _: u32 = a.random();
            } else {
                let _: f64 = a.random();
            }
        }
        let mut b = at(7, position(&a));
        let next: Vec<u64> = (0..200).map(|_| a.random()).collect();
        let again: Vec<u64> = (0..200).map(|_| b.random()).collect();
        assert_eq!(next, again);
        assert_ne!(at(7, 0).random::<u64>(), next[0]);
    }
}
