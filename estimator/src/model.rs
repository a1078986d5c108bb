//! A trained estimator: the network, the sensory set it reads and where it came from.

use crate::error::{BlobError, EstimateError};
use crate::filter::{InputFilterState, InputLowPass};
use crate::network::{Estimate, Network, NetworkWeights};
use crate::provenance::Provenance;
use crate::sensory::SensorySet;
use crate::validate::check_input_count;

/// A network together with its sensory set and provenance: what one weight blob holds. With feature `encode`,
/// `Model::encode` (defined with the encoder in `blob`) writes it back as a blob.
///
/// The default (Rust) layout on purpose: `repr(C)` with the one-byte set first saves a little flash but makes
/// `MaybeUninit::write(Model::empty())` build the whole model on the stack first (README: Measurements).
#[derive(Debug, Clone, PartialEq)]
pub struct Model<const MAX_INPUTS: usize = 6, const MAX_HIDDEN: usize = 32> {
    /// The signals the network reads, in input order (SPEC §5.3).
    pub sensory_set: SensorySet,
    /// The network; its input count is `sensory_set.input_count()`.
    pub network: Network<MAX_INPUTS, MAX_HIDDEN>,
    /// Where the network came from.
    pub provenance: Provenance,
    /// The low-pass the network reads its inputs through (`None`: the inputs as measured). The network was
    /// trained on inputs filtered so; run [`Model::input_filter_state`] over the frames before estimating.
    pub input_filter: Option<InputLowPass>,
}

impl<const MAX_INPUTS: usize, const MAX_HIDDEN: usize> Model<MAX_INPUTS, MAX_HIDDEN> {
    /// An empty model (no inputs, no hidden units: it refuses every estimate), usable in `const` and `static`, to
    /// decode into with [`crate::blob::decode_into`].
    pub const fn empty() -> Self {
        Model {
            sensory_set: SensorySet::BioInspired,
            network: Network::zeroed(),
            provenance: Provenance::empty(),
            input_filter: None,
        }
    }

    /// Writes [`Model::empty`] into `slot` in place and returns it: what a firmware does with its static model
    /// buffers, where `slot.write(Model::empty())` would build the 2 KiB model on the stack first when compiled
    /// for size.
    #[allow(unsafe_code)]
    pub fn write_empty(slot: &mut core::mem::MaybeUninit<Self>) -> &mut Self {
        let model = slot.as_mut_ptr();
        // SAFETY: `model` points to a `MaybeUninit<Self>`, valid for writes and aligned. Each field is written in
        // place without reading or dropping what was there (none of them has drop glue), so once all four are
        // written the model is initialised.
        unsafe {
            core::ptr::addr_of_mut!((*model).sensory_set).write(SensorySet::BioInspired);
            Network::write_zeroed(core::ptr::addr_of_mut!((*model).network));
            core::ptr::addr_of_mut!((*model).provenance).write(Provenance::empty());
            core::ptr::addr_of_mut!((*model).input_filter).write(None);
            slot.assume_init_mut()
        }
    }

    /// Empties the model in place (no model-sized temporary): it refuses every estimate, as after a failed
    /// [`crate::blob::decode_into`].
    pub fn clear(&mut self) {
        self.network.clear();
        self.input_filter = None;
    }

    /// A model from a size-unlimited weight view; refuses weights whose input count is not the set's
    /// ([`BlobError::DimensionMismatch`]) and everything [`Network::from_weights`] refuses.
    pub fn from_weights(
        sensory_set: SensorySet,
        weights: &NetworkWeights<'_>,
        provenance: Provenance,
    ) -> Result<Self, BlobError> {
        check_input_count(sensory_set, weights.inputs)?;
        let network = Network::from_weights(weights)?;
        Ok(Model {
            sensory_set,
            network,
            provenance,
            input_filter: None,
        })
    }

    /// A fresh state of the model's input filter (pass-through without one), for one stream of frames: apply it
    /// to each frame, in order, before [`estimate`](Self::estimate).
    pub const fn input_filter_state(&self) -> InputFilterState {
        InputFilterState::new(self.input_filter)
    }

    /// [`Network::estimate`] of the model's network.
    #[inline]
    pub fn estimate(&self, inputs: &[f32]) -> Result<Estimate, EstimateError> {
        self.network.estimate(inputs)
    }
}

/// The storages a firmware sizes for its sensory set (4, 6 or 12 inputs, up to 32 hidden units) get the estimate of
/// a network of exactly that many inputs ([`Network::estimate_exact`]) compiled in this crate rather than in the
/// caller's: a firmware built for size (`opt-level = "z"`) still runs the estimate as this crate's profile compiles
/// it (`opt-level = 3` in the workspace's firmware profile), with the same bits as [`Model::estimate`].
macro_rules! estimate_compiled_here {
    ($($inputs:literal),*) => {$(
        impl Model<$inputs, 32> {
            #[doc = concat!("[`Network::estimate_exact`] for ", stringify!($inputs), " inputs, compiled in the estimator's crate (the same bits as [`Model::estimate`]).")]
            #[inline(never)]
            pub fn estimate_compiled_here(&self, inputs: &[f32]) -> Result<Estimate, EstimateError> {
                self.network.estimate_exact::<$inputs>(inputs)
            }
        }
    )*};
}

estimate_compiled_here!(4, 6, 12);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_model_written_in_place_is_the_empty_model() {
        // Over a slot full of garbage, as a firmware's static buffer may be after a warm reset.
        let mut slot = core::mem::MaybeUninit::<Model<12, 32>>::uninit();
        // SAFETY: writing bytes into a MaybeUninit is always allowed.
        #[allow(unsafe_code)]
        unsafe {
            core::ptr::write_bytes(
                slot.as_mut_ptr().cast::<u8>(),
                0xA5,
                core::mem::size_of::<Model<12, 32>>(),
            );
        }
        let written = Model::write_empty(&mut slot);
        assert_eq!(*written, Model::<12, 32>::empty());
        assert!(
            written.estimate(&[0.0; 6]).is_err(),
            "an empty model refuses every estimate"
        );
    }
}
