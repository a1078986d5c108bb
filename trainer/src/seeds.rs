//! Seeds: every random stream of a run derives from one `u64` through one mixer, so runs are portable and
//! repeatable (SPEC §9.4, §9.23).

use serde::{Deserialize, Serialize};

/// SplitMix64's finaliser: a well-mixed, portable 64-bit function of `x`. The one seed mixer of the workspace's
/// trainer and experiments.
pub const fn mix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// The three seeds of a training run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Seeds {
    /// Babbling signal (SPEC §4).
    pub babbling: u64,
    /// 70/15/15 data division (SPEC §6.4).
    pub split: u64,
    /// Weight initialisation (SPEC §6.6).
    pub initialisation: u64,
    /// Sensor noise of the babbling, when a sensor model other than ideal is chosen.
    pub sensors: u64,
}

impl Seeds {
    /// The babbling uses `seed` itself; split, initialisation and sensor noise use [`mix64`] of `seed` with stream
    /// tags 1, 2 and 3.
    pub const fn derive(seed: u64) -> Seeds {
        Seeds {
            babbling: seed,
            split: mix64(seed ^ 0x5350_4c49_5400_0001),
            initialisation: mix64(seed ^ 0x494e_4954_0000_0002),
            sensors: mix64(seed ^ 0x5345_4e53_0000_0003),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mix64_matches_the_splitmix64_reference_values() {
        // SplitMix64 seeded with 0 yields these as its first outputs (Vigna's reference implementation).
        assert_eq!(mix64(0), 0xE220_A839_7B1D_CDAF);
        assert_eq!(mix64(0x9E37_79B9_7F4A_7C15), 0x6E78_9E6A_A1B9_65F4);
    }

    #[test]
    fn the_three_streams_differ() {
        let s = Seeds::derive(7);
        assert_eq!(s.babbling, 7);
        assert_ne!(s.split, s.initialisation);
        assert_ne!(Seeds::derive(8).split, s.split);
    }
}
