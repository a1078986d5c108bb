//! The weight blob in its flash region (`BLOB` in memory.x), decoded and validated once at boot, and the
//! semihosting command line that selects the `self-test` boot mode.

use core::mem::MaybeUninit;

use firmware_example::protocol::MAX_INPUTS;
use firmware_example::{BlobFault, MAX_HIDDEN};

/// The firmware's model: any sensory set (up to 12 inputs), up to [`MAX_HIDDEN`] hidden units.
pub type Model = estimator::Model<MAX_INPUTS, MAX_HIDDEN>;

extern "C" {
    /// First byte of the weight-blob region (memory.x).
    static __weight_blob_start: u8;
    /// One past its last byte.
    static __weight_blob_end: u8;
}

/// The whole weight-blob region, as flashed.
fn region() -> &'static [u8] {
    // SAFETY: the linker script reserves [start, end) for the blob (a NOLOAD section in the BLOB region); it is
    // memory the firmware only reads.
    unsafe {
        let start = core::ptr::addr_of!(__weight_blob_start);
        let end = core::ptr::addr_of!(__weight_blob_end);
        core::slice::from_raw_parts(start, end as usize - start as usize)
    }
}

/// The model storage, in .bss (a `Model::empty()` initialiser would put 2 KiB of initial values in flash).
static mut MODEL: MaybeUninit<Model> = MaybeUninit::uninit();

/// Decodes and validates the blob in flash into the model storage, in place. Call once.
pub fn load() -> Result<&'static Model, BlobFault> {
    // SAFETY: called once, at boot, before anything else refers to MODEL; afterwards it is only read.
    let slot: &'static mut MaybeUninit<Model> = unsafe { &mut *core::ptr::addr_of_mut!(MODEL) };
    let model = slot.write(Model::empty());
    firmware_example::flash::decode_region_into::<MAX_INPUTS, MAX_HIDDEN>(region(), model)?;
    Ok(model)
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
