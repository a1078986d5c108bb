//! The weight blobs in their two flash slots (`BLOB`, `BLOB_B` in memory.x; `firmware_example::slots`): the newest
//! valid one decoded at boot, updates over the link, and the semihosting command line that selects the `self-test`
//! boot mode.

use core::mem::MaybeUninit;

use firmware_example::protocol::MAX_INPUTS;
use firmware_example::{BlobFault, MAX_HIDDEN};

/// The firmware's model: any sensory set (up to 12 inputs), up to [`MAX_HIDDEN`] hidden units.
pub type Model = estimator::Model<MAX_INPUTS, MAX_HIDDEN>;

use firmware_example::slots::{self, BootChoice, SlotHeader, SLOT_HEADER_LEN};
use firmware_example::update::{UpdateError, Updater};
use firmware_example::UpdateProgress;

use super::storage::SlotFlash;

/// The two model buffers, in .bss (a `Model::empty()` initialiser would put 2 KiB of initial values in flash per
/// model): the live one serves, the spare one takes an update's decode, then they swap.
static mut MODELS: [MaybeUninit<Model>; 2] = [MaybeUninit::uninit(), MaybeUninit::uninit()];

/// The models, the slot the live one came from, and the update in progress.
pub struct Store {
    models: [&'static mut Model; 2],
    live: usize,
    state: Result<BootChoice, BlobFault>,
    flash: SlotFlash,
    updater: Updater,
}

/// Decodes the newest valid slot into the first model buffer, in place. Call once.
pub fn boot() -> Store {
    // SAFETY: called once, at boot, before anything else refers to MODELS; afterwards only the `Store` holds them.
    let [a, b] = unsafe { &mut *core::ptr::addr_of_mut!(MODELS) };
    let (first, second) = (empty_model(a), empty_model(b));
    let flash = SlotFlash::new();
    let state = slots::boot_into([flash.slot(0), flash.slot(1)], first);
    Store {
        models: [first, second],
        live: 0,
        state,
        flash,
        updater: Updater::new(),
    }
}

/// Writes an empty model into `slot`, in place (a separate function, so that the empty model is built where it
/// goes and not as a 2 KiB stack temporary; the `profile` HIL test checks the stack).
#[inline(never)]
fn empty_model(slot: &'static mut MaybeUninit<Model>) -> &'static mut Model {
    slot.write(Model::empty())
}

impl Store {
    /// The live model, or why there is none.
    pub fn loaded(&self) -> Result<&Model, BlobFault> {
        match self.state {
            Ok(_) => Ok(&*self.models[self.live]),
            Err(fault) => Err(fault),
        }
    }

    /// `UpdateBegin`: erase the slot the live model did not come from.
    pub fn update_begin(&mut self, length: u32, crc32: u32) -> Result<UpdateProgress, UpdateError> {
        let target = match self.state {
            Ok(choice) => 1 - choice.slot,
            Err(_) => 1,
        };
        self.updater.begin(&mut self.flash, target, length, crc32)?;
        Ok(UpdateProgress::Receiving { next_offset: 0 })
    }

    /// `UpdateChunk`.
    pub fn update_chunk(&mut self, offset: u32, data: &[u8]) -> Result<UpdateProgress, UpdateError> {
        let next_offset = self.updater.chunk(&mut self.flash, offset, data)?;
        Ok(UpdateProgress::Receiving { next_offset })
    }

    /// `UpdateCommit`: check the transfer, decode it into the spare model, write the slot header, switch.
    pub fn update_commit(&mut self) -> Result<UpdateProgress, UpdateError> {
        let arrived = self.updater.finish()?;
        let slot_bytes = self.flash.slot(arrived.slot);
        let blob = &slot_bytes[SLOT_HEADER_LEN..SLOT_HEADER_LEN + arrived.length as usize];
        let spare = 1 - self.live;
        estimator::blob::decode_into(blob, None, self.models[spare])
            .map_err(|e| UpdateError::Invalid(BlobFault::from(e)))?;
        let sequence = self.state.map_or(1, |choice| choice.sequence.wrapping_add(1));
        let header = SlotHeader::for_blob(sequence, blob);
        Updater::write_header(&mut self.flash, arrived.slot, &header)?;
        self.live = spare;
        self.state = Ok(BootChoice {
            slot: arrived.slot,
            sequence,
        });
        Ok(UpdateProgress::Committed {
            slot: arrived.slot as u8,
            sequence,
        })
    }
}

/// Whether QEMU was started with the semihosting argument `self-test`
/// (`-semihosting-config enable=on,target=native,arg=firmware-example,arg=self-test`).
pub fn self_test_requested() -> bool {
    #[cfg(feature = "semihosting")]
    {
        let mut line = [0u8; 64];
        let mut block: [usize; 2] = [line.as_mut_ptr() as usize, line.len()];
        // SAFETY: SYS_GET_CMDLINE writes at most `block[1]` bytes into `line` and the length into `block[1]`; the
        // block is passed by address (the asm may read and write memory).
        let failed = unsafe {
            cortex_m_semihosting::syscall1(cortex_m_semihosting::nr::GET_CMDLINE, block.as_mut_ptr() as usize)
        };
        if failed != 0 {
            return false;
        }
        // SAFETY: `block` is a live local; read it after the host wrote it.
        let len = unsafe { core::ptr::read_volatile(&block[1]) }.min(line.len());
        line[..len].split(|&b| b == b' ').any(|word| word == b"self-test")
    }
    #[cfg(not(feature = "semihosting"))]
    false
}
