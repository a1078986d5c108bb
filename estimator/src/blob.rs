//! The versioned weight blob: magic, format version, a postcard-encoded body, a CRC-32 (layout: `BLOB.md`).
//!
//! Decoding ([`decode`], [`decode_expecting`], [`inspect`]) works in `no_std` into fixed storage and never panics
//! on any bytes. Encoding (`encode`, `Model::encode`) needs feature `encode` and writes into a caller's
//! buffer ([`max_encoded_len`] bytes are always enough).
//!
//! Decoding checks, in this order: length ≥ 4 and the magic, the version byte, length ≥ 9, the CRC-32 of everything
//! before the last four bytes, then the body field by field (sensory set, dimensions against the set and the
//! storage capacity, every array length, every value finite, every range by the range rule), and that nothing is
//! left over; `BLOB.md` ("What the decoder refuses") lists every check with its error.

use crate::crc::crc32;
use crate::error::BlobError;
use crate::filter::InputLowPass;
use crate::model::Model;
use crate::network::Network;
use crate::provenance::{set_ascii_label, Provenance, StopReason, PLANT_PRESET_CAPACITY};
use crate::sensory::SensorySet;
use crate::signature::{Image, Trailer};
use crate::validate::{check_input_count, finite, range_gain};

/// The four magic bytes every weight blob starts with.
pub const MAGIC: [u8; 4] = *b"IOWB";

pub use crate::format::{FORMAT_VERSION, FORMAT_VERSION_UNFILTERED};

/// Bytes before the postcard body: magic and version.
pub const HEADER_LEN: usize = 5;

/// Bytes of the trailing CRC-32 (little-endian).
pub const CRC_LEN: usize = 4;

/// Most bytes [`Provenance`] takes in the body (u64 and u32 varints at their longest, a full label).
pub const PROVENANCE_MAX_LEN: usize = 10 + 4 + 1 + PLANT_PRESET_CAPACITY + 3 * 4 + 5 + 5 + 1 + 1;

/// Bytes of the input filter a version-2 body ends with (three f32: τ, T, α).
pub const INPUT_FILTER_LEN: usize = 3 * 4;

/// Everything [`inspect`] can tell about a blob without storage for its weights.
#[derive(Debug, Clone, PartialEq)]
pub struct BlobHeader {
    /// The format version byte.
    pub format_version: u8,
    /// The sensory set the network reads.
    pub sensory_set: SensorySet,
    /// Number of inputs R (the set's input count).
    pub inputs: usize,
    /// Number of hidden units H.
    pub hidden: usize,
    /// mapminmax lower bound of each input (R values).
    pub input_min: heapless::Vec<f32, { SensorySet::MAX_INPUTS }>,
    /// mapminmax upper bound of each input (R values).
    pub input_max: heapless::Vec<f32, { SensorySet::MAX_INPUTS }>,
    /// mapminmax range of the target joint angle, lower bound (rad).
    pub target_min_rad: f32,
    /// mapminmax range of the target joint angle, upper bound (rad).
    pub target_max_rad: f32,
    /// Where the network came from.
    pub provenance: Provenance,
    /// The low-pass the network reads its inputs through (version 2), or `None` (version 1).
    pub input_filter: Option<InputLowPass>,
    /// The CRC-32 stored in the blob's last four bytes.
    pub crc_stored: u32,
    /// The CRC-32 of the bytes before it.
    pub crc_computed: u32,
    /// Length of the blob in bytes (without a signature trailer).
    pub encoded_len: usize,
    /// The signature trailer of a signed image (not verified: [`crate::signature::verify`] does that).
    pub signature: Option<Trailer>,
}

impl BlobHeader {
    /// Whether the stored CRC matches (if not, every other field is suspect).
    pub fn crc_ok(&self) -> bool {
        self.crc_stored == self.crc_computed
    }

    /// Number of weights and biases: H·(R + 2) + 1 (SPEC §6.2: 121 for 6-15-1).
    pub fn parameter_count(&self) -> usize {
        self.hidden
            .saturating_mul(self.inputs.saturating_add(2))
            .saturating_add(1)
    }
}

/// Decodes a weight blob into fixed storage. `bytes` must be exactly one blob, or one signed image (whose
/// signature is not checked here: [`crate::signature`]).
pub fn decode<const MAX_INPUTS: usize, const MAX_HIDDEN: usize>(
    bytes: &[u8],
) -> Result<Model<MAX_INPUTS, MAX_HIDDEN>, BlobError> {
    decode_inner(bytes, None)
}

/// [`decode`], refusing a network for any other set than `expected` ([`BlobError::WrongSensorySet`]).
pub fn decode_expecting<const MAX_INPUTS: usize, const MAX_HIDDEN: usize>(
    bytes: &[u8],
    expected: SensorySet,
) -> Result<Model<MAX_INPUTS, MAX_HIDDEN>, BlobError> {
    decode_inner(bytes, Some(expected))
}

/// Reads a blob's header, dimensions, ranges and provenance, and its CRC status, without storage for the weights.
/// A CRC mismatch is reported in the header ([`BlobHeader::crc_ok`]) if the body still parses, as
/// [`BlobError::BadCrc`] if it does not.
pub fn inspect(bytes: &[u8]) -> Result<BlobHeader, BlobError> {
    let framed = Framed::split(bytes)?;
    let mut sink = HeaderSink {
        input_min: heapless::Vec::new(),
        input_max: heapless::Vec::new(),
    };
    let mut provenance = Provenance::empty();
    let mut r = Reader::new(framed.body);
    match parse_body(&mut r, framed.version, None, &mut sink, &mut provenance) {
        Some(body) => Ok(BlobHeader {
            format_version: framed.version,
            sensory_set: body.sensory_set,
            inputs: body.inputs,
            hidden: body.hidden,
            input_min: sink.input_min,
            input_max: sink.input_max,
            target_min_rad: body.target_min_rad,
            target_max_rad: body.target_max_rad,
            provenance,
            input_filter: body.input_filter,
            crc_stored: framed.crc_stored,
            crc_computed: framed.crc_computed,
            encoded_len: framed.len,
            signature: Image::split(bytes).trailer,
        }),
        None => Err(framed.crc_error().unwrap_or(r.error)),
    }
}

fn decode_inner<const MAX_INPUTS: usize, const MAX_HIDDEN: usize>(
    bytes: &[u8],
    expected: Option<SensorySet>,
) -> Result<Model<MAX_INPUTS, MAX_HIDDEN>, BlobError> {
    let mut model = Model::empty();
    decode_into(bytes, expected, &mut model)?;
    Ok(model)
}

/// Decodes a weight blob straight into `model`, optionally refusing any set but `expected`: no model-sized
/// temporaries, so a firmware can decode into a `static` model with a small stack ([`decode`] needs about twice
/// the model's size of stack). On error `model` holds an empty network (0 inputs) that refuses every estimate
/// with [`crate::EstimateError::WrongInputCount`].
pub fn decode_into<const MAX_INPUTS: usize, const MAX_HIDDEN: usize>(
    bytes: &[u8],
    expected: Option<SensorySet>,
    model: &mut Model<MAX_INPUTS, MAX_HIDDEN>,
) -> Result<(), BlobError> {
    model.network.clear();
    let framed = Framed::split(bytes)?;
    if let Some(e) = framed.crc_error() {
        return Err(e);
    }
    let mut r = Reader::new(framed.body);
    let mut provenance = Provenance::empty();
    let mut sink = NetworkSink {
        network: &mut model.network,
    };
    match parse_body(&mut r, framed.version, expected, &mut sink, &mut provenance) {
        Some(body) => {
            let network = &mut model.network;
            network.inputs = body.inputs;
            network.hidden = body.hidden;
            network.b2 = body.b2;
            model.sensory_set = body.sensory_set;
            model.provenance = provenance;
            model.input_filter = body.input_filter;
            Ok(())
        }
        None => {
            model.network.clear();
            Err(r.error)
        }
    }
}

/// A blob split into version, body and CRC (magic and version checked, CRC computed but not yet judged).
struct Framed<'a> {
    version: u8,
    /// Bytes of the blob (the image less its signature trailer).
    len: usize,
    body: &'a [u8],
    crc_stored: u32,
    crc_computed: u32,
}

impl<'a> Framed<'a> {
    /// Splits a blob, or the blob of a signed image (its trailer left unchecked: [`crate::signature`]).
    fn split(image: &'a [u8]) -> Result<Self, BlobError> {
        let bytes = Image::split(image).blob;
        let (magic, rest) = bytes.split_first_chunk::<4>().ok_or(BlobError::Truncated)?;
        if *magic != MAGIC {
            return Err(BlobError::BadMagic);
        }
        let (&version, _) = rest.split_first().ok_or(BlobError::Truncated)?;
        if !(FORMAT_VERSION_UNFILTERED..=FORMAT_VERSION).contains(&version) {
            return Err(BlobError::UnsupportedVersion { found: version });
        }
        let (covered, crc_bytes) = bytes.split_last_chunk::<CRC_LEN>().ok_or(BlobError::Truncated)?;
        let body = covered.get(HEADER_LEN..).ok_or(BlobError::Truncated)?;
        Ok(Framed {
            version,
            len: bytes.len(),
            body,
            crc_stored: u32::from_le_bytes(*crc_bytes),
            crc_computed: crc32(covered),
        })
    }

    fn crc_error(&self) -> Option<BlobError> {
        (self.crc_stored != self.crc_computed).then_some(BlobError::BadCrc {
            stored: self.crc_stored,
            computed: self.crc_computed,
        })
    }
}

/// The fixed-size part of a parsed body; the arrays went to a [`Sink`], the provenance to the caller's.
struct Body {
    sensory_set: SensorySet,
    inputs: usize,
    hidden: usize,
    target_min_rad: f32,
    target_max_rad: f32,
    b2: f32,
    input_filter: Option<InputLowPass>,
}

/// The body's f32 arrays, in blob order.
#[derive(Clone, Copy)]
enum Array {
    InputMin,
    InputMax,
    W1,
    B1,
    W2,
}

/// Where [`parse_body`] puts the arrays. Values arrive checked finite.
trait Sink {
    /// Called once the dimensions are known (R is already the set's input count, H ≥ 1), before any array.
    fn dims(&mut self, inputs: usize, hidden: usize) -> Result<(), BlobError>;
    /// The target range (both ends checked finite); refuses an empty one.
    fn target_range(&mut self, min_rad: f32, max_rad: f32) -> Result<(), BlobError>;
    /// Entry (`row`, `col`) of `array` (row 0 for the one-dimensional arrays; W1 is H rows of R). All the input
    /// lower bounds arrive before any upper bound, and an upper bound may refuse its range.
    fn put(&mut self, array: Array, row: usize, col: usize, v: f32) -> Result<(), BlobError>;
}

/// Fills a [`Network`], checking capacity.
struct NetworkSink<'a, const MI: usize, const MH: usize> {
    network: &'a mut Network<MI, MH>,
}

impl<const MI: usize, const MH: usize> Sink for NetworkSink<'_, MI, MH> {
    fn dims(&mut self, inputs: usize, hidden: usize) -> Result<(), BlobError> {
        Network::<MI, MH>::check_capacity(inputs, hidden)
    }
    fn target_range(&mut self, min_rad: f32, max_rad: f32) -> Result<(), BlobError> {
        self.network.set_target_range(min_rad, max_rad)
    }
    fn put(&mut self, array: Array, row: usize, col: usize, v: f32) -> Result<(), BlobError> {
        let net = &mut *self.network;
        let slot = match array {
            Array::InputMax => {
                let min = net.input_min.get(col).copied().unwrap_or(0.0);
                return net.set_input_range(col, min, v);
            }
            Array::W1 => {
                net.set_w1(row, col, v);
                return Ok(());
            }
            Array::InputMin => net.input_min.get_mut(col),
            Array::B1 => net.b1.get_mut(col),
            Array::W2 => net.w2.get_mut(col),
        };
        if let Some(slot) = slot {
            *slot = v;
        }
        Ok(())
    }
}

/// Keeps only the input ranges (for [`inspect`]).
struct HeaderSink {
    input_min: heapless::Vec<f32, { SensorySet::MAX_INPUTS }>,
    input_max: heapless::Vec<f32, { SensorySet::MAX_INPUTS }>,
}

impl Sink for HeaderSink {
    fn dims(&mut self, _inputs: usize, _hidden: usize) -> Result<(), BlobError> {
        Ok(())
    }
    fn target_range(&mut self, min_rad: f32, max_rad: f32) -> Result<(), BlobError> {
        range_gain("target_range", 0, min_rad, max_rad).map(|_| ())
    }
    fn put(&mut self, array: Array, _row: usize, col: usize, v: f32) -> Result<(), BlobError> {
        // R ≤ SensorySet::MAX_INPUTS, so the pushes never fail; ignoring their result keeps the path panic-free.
        match array {
            Array::InputMin => {
                let _ = self.input_min.push(v);
            }
            Array::InputMax => {
                let min = self.input_min.get(col).copied().unwrap_or(0.0);
                range_gain("input_range", col, min, v)?;
                let _ = self.input_max.push(v);
            }
            Array::W1 | Array::B1 | Array::W2 => {}
        }
        Ok(())
    }
}

/// Reads postcard's wire format (LEB128 varints, little-endian f32, raw u8) one value after another.
///
/// Hand-written rather than `postcard::take_from_bytes`, which costs more flash through serde's generic machinery
/// (README: Measurements); it accepts exactly what postcard 1.x accepts for these types, with `inputs` and `hidden`
/// read as `u32` (a test decodes the body with postcard itself and compares), except that it reads sequence and
/// string lengths as `u32` varints too (at most 5 bytes), where postcard on a 64-bit host reads a `usize` of up to
/// 10 (`BLOB.md`, "Varint widths"). Every read returns `None` on failure and leaves the reason in `error`: one
/// small `Option` per read instead of a `Result` carrying the whole [`BlobError`] back through every caller.
struct Reader<'a> {
    rest: &'a [u8],
    /// Why the last read that returned `None` failed.
    error: BlobError,
}

impl<'a> Reader<'a> {
    fn new(rest: &'a [u8]) -> Self {
        Reader {
            rest,
            error: BlobError::Truncated,
        }
    }

    /// Records `error` and fails.
    fn fail<T>(&mut self, error: BlobError) -> Option<T> {
        self.error = error;
        None
    }

    /// `Some` of an `Ok`, or records the error and fails.
    fn lift<T>(&mut self, result: Result<T, BlobError>) -> Option<T> {
        match result {
            Ok(v) => Some(v),
            Err(e) => self.fail(e),
        }
    }

    /// The next `n` bytes.
    #[inline(never)]
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        match self.rest.split_at_checked(n) {
            Some((taken, rest)) => {
                self.rest = rest;
                Some(taken)
            }
            None => self.fail(BlobError::Truncated),
        }
    }

    /// One raw byte (postcard's `u8`).
    fn u8(&mut self) -> Option<u8> {
        self.take(1)?.first().copied()
    }

    /// An unsigned LEB128 varint (postcard's `u32` with `max_bytes` 5 and `last_max` 0x0F, `u64` with 10 and
    /// 0x01): 7 bits per byte, least significant first, high bit set on every byte but the last; longer than
    /// `max_bytes`, or a last (`max_bytes`-th) byte above `last_max`, is malformed.
    #[inline(never)]
    fn varint(&mut self, field: &'static str, max_bytes: u32, last_max: u8) -> Option<u64> {
        let mut value = 0_u64;
        let mut shift = 0;
        for i in 1..=max_bytes {
            let byte = self.u8()?;
            value |= u64::from(byte & 0x7F) << shift;
            shift += 7;
            if byte & 0x80 == 0 {
                if i == max_bytes && byte > last_max {
                    break;
                }
                return Some(value);
            }
        }
        self.fail(BlobError::Malformed { field })
    }

    /// A 32-bit varint (postcard's `u32`). Not inlined: its `Option<u32>` comes back in registers, where the
    /// `Option<u64>` of [`Reader::varint`] goes through memory.
    #[inline(never)]
    fn u32(&mut self, field: &'static str) -> Option<u32> {
        // At most 32 bits by construction.
        Some(self.varint(field, 5, 0x0F)? as u32)
    }

    /// A 32-bit varint (postcard's `u32`, and the same bytes as a sequence length) as a usize.
    fn usize(&mut self, field: &'static str) -> Option<usize> {
        let v = self.u32(field)?;
        match usize::try_from(v) {
            Ok(v) => Some(v),
            Err(_) => self.fail(BlobError::Malformed { field }),
        }
    }

    /// An f32 of any value: four bytes, little-endian IEEE-754.
    #[inline(never)]
    fn raw_f32(&mut self) -> Option<f32> {
        let bytes = self.take(4)?;
        Some(f32::from_le_bytes(bytes.try_into().ok()?))
    }

    /// A finite f32.
    fn f32(&mut self, field: &'static str, index: usize) -> Option<f32> {
        let v = self.raw_f32()?;
        self.lift(finite(field, index, v))
    }

    /// A sequence length prefix that must equal `expected`.
    fn length(&mut self, field: &'static str, expected: usize) -> Option<()> {
        let found = self.usize(field)?;
        if found != expected {
            return self.fail(BlobError::DimensionMismatch {
                field,
                expected,
                found,
            });
        }
        Some(())
    }

    /// A sequence of `rows · cols` finite f32, row-major, into `sink`.
    fn f32s(
        &mut self,
        sink: &mut impl Sink,
        array: Array,
        field: &'static str,
        rows: usize,
        cols: usize,
    ) -> Option<()> {
        // cols ≤ 12, so this only overflows for absurd hidden counts on 16/32-bit targets.
        let Some(len) = rows.checked_mul(cols) else {
            return self.fail(BlobError::Malformed { field: "hidden" });
        };
        self.length(field, len)?;
        for row in 0..rows {
            for col in 0..cols {
                let v = self.f32(field, row * cols + col)?;
                let put = sink.put(array, row, col, v);
                self.lift(put)?;
            }
        }
        Some(())
    }

    /// The provenance, field by field in declaration order (what postcard's derived encoding writes), into `p`.
    fn provenance(&mut self, p: &mut Provenance) -> Option<()> {
        p.seed = self.varint("provenance.seed", 10, 0x01)?;
        p.babbling_seconds = self.raw_f32()?;
        let len = self.usize("provenance.plant_preset")?;
        let label = self.take(len)?;
        if !set_ascii_label(&mut p.plant_preset, label) {
            return self.fail(BlobError::Malformed {
                field: "provenance.plant_preset",
            });
        }
        p.training_mse_rad2 = self.raw_f32()?;
        p.validation_mse_rad2 = self.raw_f32()?;
        p.test_mse_rad2 = self.raw_f32()?;
        p.epochs_run = self.u32("provenance.epochs_run")?;
        p.best_epoch = self.u32("provenance.best_epoch")?;
        let code = self.u32("provenance.stop_reason")?;
        p.stop_reason = match StopReason::from_code(code) {
            Some(reason) => reason,
            None => {
                return self.fail(BlobError::Malformed {
                    field: "provenance.stop_reason",
                })
            }
        };
        p.training_mode = self.u8()?;
        Some(())
    }

    /// The input filter of a version-2 body.
    fn input_filter(&mut self) -> Option<InputLowPass> {
        let filter = InputLowPass {
            time_constant_s: self.raw_f32()?,
            sample_period_s: self.raw_f32()?,
            alpha: self.raw_f32()?,
        };
        let valid = filter.validate();
        self.lift(valid)?;
        Some(filter)
    }
}

/// Parses the postcard body (everything between the version byte and the CRC) of format `version`, in the order of
/// `BLOB.md`: the arrays into `sink`, the provenance into `provenance`. On `None` the reason is in `r.error`.
fn parse_body(
    r: &mut Reader<'_>,
    version: u8,
    expected: Option<SensorySet>,
    sink: &mut impl Sink,
    provenance: &mut Provenance,
) -> Option<Body> {
    let code = r.u8()?;
    let Some(sensory_set) = SensorySet::from_code(code) else {
        return r.fail(BlobError::UnknownSensorySet { code });
    };
    if let Some(expected) = expected {
        if expected != sensory_set {
            return r.fail(BlobError::WrongSensorySet {
                expected,
                found: sensory_set,
            });
        }
    }
    let inputs = r.usize("inputs")?;
    r.lift(check_input_count(sensory_set, inputs))?;
    let hidden = r.usize("hidden")?;
    if hidden == 0 {
        return r.fail(BlobError::DimensionMismatch {
            field: "hidden",
            expected: 1,
            found: 0,
        });
    }
    r.lift(sink.dims(inputs, hidden))?;

    r.f32s(sink, Array::InputMin, "input_min", 1, inputs)?;
    r.f32s(sink, Array::InputMax, "input_max", 1, inputs)?;
    let target_min_rad = r.f32("target_min_rad", 0)?;
    let target_max_rad = r.f32("target_max_rad", 0)?;
    r.lift(sink.target_range(target_min_rad, target_max_rad))?;
    r.f32s(sink, Array::W1, "w1", hidden, inputs)?;
    r.f32s(sink, Array::B1, "b1", 1, hidden)?;
    r.f32s(sink, Array::W2, "w2", 1, hidden)?;
    let b2 = r.f32("b2", 0)?;
    r.provenance(provenance)?;
    let input_filter = if version >= 2 {
        Some(r.input_filter()?)
    } else {
        None
    };
    if !r.rest.is_empty() {
        let count = r.rest.len();
        return r.fail(BlobError::TrailingBytes { count });
    }
    Some(Body {
        sensory_set,
        inputs,
        hidden,
        target_min_rad,
        target_max_rad,
        b2,
        input_filter,
    })
}

/// Bytes of the varint (LEB128, as postcard writes integers and lengths) of `v`.
const fn varint_len(v: usize) -> usize {
    let mut n = 1;
    let mut v = v >> 7;
    while v != 0 {
        n += 1;
        v >>= 7;
    }
    n
}

/// Bytes of a length-prefixed f32 sequence of `len` values.
const fn f32_seq_len(len: usize) -> usize {
    varint_len(len).saturating_add(len.saturating_mul(4))
}

/// An upper bound of the blob size of an `inputs`-`hidden`-1 network, with an input filter (exact but for the
/// provenance, counted at its longest, [`PROVENANCE_MAX_LEN`]): the formula of `BLOB.md` ("Sizes") with the
/// provenance at 55 bytes and the filter's 12. 6-15-1: 624 bytes at most (612 without a filter); the golden blobs
/// take 587 (599 with a filter), and 579 is the least (empty label, one-byte varints, no filter). Counts the
/// minimal varints the encoder writes (a blob with non-minimal ones, which [`decode`] accepts, can be longer);
/// `tests/blob_spec.rs` checks these figures.
pub const fn max_encoded_len(inputs: usize, hidden: usize) -> usize {
    let mut n = HEADER_LEN + 1; // magic, version, sensory set
    n += varint_len(inputs) + varint_len(hidden);
    n += 2 * f32_seq_len(inputs) + 2 * 4; // input ranges, target range
    n = n.saturating_add(f32_seq_len(inputs.saturating_mul(hidden)));
    n = n
        .saturating_add(f32_seq_len(hidden).saturating_mul(2))
        .saturating_add(4); // b1, w2, b2
    n.saturating_add(PROVENANCE_MAX_LEN + INPUT_FILTER_LEN + CRC_LEN)
}

#[cfg(feature = "encode")]
pub use encoder::encode;

#[cfg(feature = "encode")]
mod encoder {
    use serde::Serialize;

    use super::{max_encoded_len, FORMAT_VERSION, FORMAT_VERSION_UNFILTERED, MAGIC};
    use crate::crc::crc32;
    use crate::error::BlobError;
    use crate::filter::InputLowPass;
    use crate::model::Model;
    use crate::network::NetworkWeights;
    use crate::provenance::Provenance;
    use crate::sensory::SensorySet;
    use crate::validate::check_input_count;

    /// Writes postcard values one after another into a byte slice.
    struct Writer<'a> {
        out: &'a mut [u8],
        pos: usize,
        needed: usize,
    }

    impl Writer<'_> {
        fn put<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), BlobError> {
            let needed = self.needed;
            let available = self.out.len();
            let free = self
                .out
                .get_mut(self.pos..)
                .ok_or(BlobError::BufferTooSmall { needed, available })?;
            let used = postcard::to_slice(value, free)
                .map_err(|_| BlobError::BufferTooSmall { needed, available })?
                .len();
            self.pos += used;
            Ok(())
        }

        fn raw(&mut self, bytes: &[u8]) -> Result<(), BlobError> {
            let end = self.pos + bytes.len();
            let (needed, available) = (self.needed, self.out.len());
            let dest = self
                .out
                .get_mut(self.pos..end)
                .ok_or(BlobError::BufferTooSmall { needed, available })?;
            dest.copy_from_slice(bytes);
            self.pos = end;
            Ok(())
        }

        /// A length-prefixed f32 sequence (postcard's encoding of `&[f32]`).
        fn f32_seq(&mut self, len: usize, values: impl Iterator<Item = f32>) -> Result<(), BlobError> {
            self.put(&len)?;
            for v in values {
                self.put(&v)?;
            }
            Ok(())
        }
    }

    /// A network's arrays in the order the blob stores them.
    struct Parts<'a, W1: Iterator<Item = f32>> {
        inputs: usize,
        hidden: usize,
        input_min: &'a [f32],
        input_max: &'a [f32],
        target_min_rad: f32,
        target_max_rad: f32,
        w1: W1,
        b1: &'a [f32],
        w2: &'a [f32],
        b2: f32,
    }

    fn write<W1: Iterator<Item = f32>>(
        set: SensorySet,
        parts: Parts<'_, W1>,
        provenance: &Provenance,
        input_filter: Option<&InputLowPass>,
        out: &mut [u8],
    ) -> Result<usize, BlobError> {
        if let Some(filter) = input_filter {
            filter.validate()?;
        }
        let needed = max_encoded_len(parts.inputs, parts.hidden);
        let mut w = Writer { out, pos: 0, needed };
        w.raw(&MAGIC)?;
        w.raw(&[if input_filter.is_some() {
            FORMAT_VERSION
        } else {
            FORMAT_VERSION_UNFILTERED
        }])?;
        w.put(&set.code())?;
        w.put(&parts.inputs)?;
        w.put(&parts.hidden)?;
        w.f32_seq(parts.inputs, parts.input_min.iter().copied())?;
        w.f32_seq(parts.inputs, parts.input_max.iter().copied())?;
        w.put(&parts.target_min_rad)?;
        w.put(&parts.target_max_rad)?;
        w.f32_seq(parts.inputs * parts.hidden, parts.w1)?;
        w.f32_seq(parts.hidden, parts.b1.iter().copied())?;
        w.f32_seq(parts.hidden, parts.w2.iter().copied())?;
        w.put(&parts.b2)?;
        w.put(provenance)?;
        if let Some(filter) = input_filter {
            w.put(&filter.time_constant_s)?;
            w.put(&filter.sample_period_s)?;
            w.put(&filter.alpha)?;
        }
        let crc = crc32(w.out.get(..w.pos).unwrap_or(&[]));
        w.raw(&crc.to_le_bytes())?;
        Ok(w.pos)
    }

    /// Encodes a network of any size as a weight blob into `out`; returns the number of bytes written. With an
    /// `input_filter` the blob is version 2, without one version 1.
    ///
    /// Refuses weights that [`NetworkWeights::validate`] refuses, an input count that is not the set's, a filter
    /// that [`InputLowPass::validate`] refuses, and a buffer too small ([`BlobError::BufferTooSmall`];
    /// [`max_encoded_len`] bytes always suffice).
    pub fn encode(
        sensory_set: SensorySet,
        weights: &NetworkWeights<'_>,
        provenance: &Provenance,
        input_filter: Option<&InputLowPass>,
        out: &mut [u8],
    ) -> Result<usize, BlobError> {
        check_input_count(sensory_set, weights.inputs)?;
        weights.validate()?;
        provenance.validate()?;
        let parts = Parts {
            inputs: weights.inputs,
            hidden: weights.hidden,
            input_min: weights.input_min,
            input_max: weights.input_max,
            target_min_rad: weights.target_min_rad,
            target_max_rad: weights.target_max_rad,
            w1: weights.w1.iter().copied(),
            b1: weights.b1,
            w2: weights.w2,
            b2: weights.b2,
        };
        write(sensory_set, parts, provenance, input_filter, out)
    }

    impl<const MAX_INPUTS: usize, const MAX_HIDDEN: usize> Model<MAX_INPUTS, MAX_HIDDEN> {
        /// Encodes the model as a weight blob into `out`; returns the number of bytes written.
        pub fn encode(&self, out: &mut [u8]) -> Result<usize, BlobError> {
            let net = &self.network;
            check_input_count(self.sensory_set, net.inputs)?;
            self.provenance.validate()?;
            let inputs = net.inputs;
            let parts = Parts {
                inputs,
                hidden: net.hidden,
                input_min: net.input_min(),
                input_max: net.input_max(),
                target_min_rad: net.target_min_rad,
                target_max_rad: net.target_max_rad,
                w1: (0..net.hidden).flat_map(move |j| (0..inputs).filter_map(move |i| net.w1(j, i))),
                b1: net.b1(),
                w2: net.w2(),
                b2: net.b2,
            };
            write(
                self.sensory_set,
                parts,
                &self.provenance,
                self.input_filter.as_ref(),
                out,
            )
        }
    }
}
