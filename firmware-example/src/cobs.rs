//! Consistent Overhead Byte Stuffing (COBS): the framing of the serial link.
//!
//! An encoded frame contains no zero byte, so a single `0x00` ends every frame on the wire. Encoding a payload of
//! `n` bytes produces at most `n + n / 254 + 1` bytes ([`max_encoded_len`]).
//!
//! Encoding: the payload is cut at each zero byte (and after each run of 254 non-zero bytes); every piece is written
//! as one code byte (the piece's length + 1) followed by the piece without its zero. Decoding reverses this.

/// What went wrong while COBS-decoding a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum CobsError {
    /// A zero byte inside the frame (zero is only the delimiter).
    ZeroInFrame,
    /// A code byte points past the end of the frame.
    Truncated,
    /// The output buffer is too small.
    BufferTooSmall,
}

impl core::fmt::Display for CobsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            CobsError::ZeroInFrame => f.write_str("zero byte inside a COBS frame"),
            CobsError::Truncated => f.write_str("COBS code byte points past the end of the frame"),
            CobsError::BufferTooSmall => f.write_str("buffer too small for the COBS frame"),
        }
    }
}

impl core::error::Error for CobsError {}

/// The most bytes [`encode`] writes for a payload of `payload_len` bytes (the delimiter not included).
pub const fn max_encoded_len(payload_len: usize) -> usize {
    payload_len + payload_len / 254 + 1
}

/// COBS-encodes `payload` into `out` (without the trailing `0x00` delimiter) and returns the encoded length.
pub fn encode(payload: &[u8], out: &mut [u8]) -> Result<usize, CobsError> {
    let mut code_at = 0usize; // where the current piece's code byte goes
    let mut write = 1usize;
    let mut code: u8 = 1;
    if out.is_empty() {
        return Err(CobsError::BufferTooSmall);
    }
    for &byte in payload {
        if byte == 0 {
            out[code_at] = code;
            code_at = write;
            write += 1;
            code = 1;
        } else {
            *out.get_mut(write).ok_or(CobsError::BufferTooSmall)? = byte;
            write += 1;
            code += 1;
            if code == 0xFF {
                out[code_at] = code;
                code_at = write;
                write += 1;
                code = 1;
            }
        }
        if code_at >= out.len() {
            return Err(CobsError::BufferTooSmall);
        }
    }
    out[code_at] = code;
    Ok(write)
}

/// Decodes the COBS frame in `frame` (the delimiter already removed) in place; returns the payload length, the
/// payload being `frame[..len]`.
pub fn decode_in_place(frame: &mut [u8]) -> Result<usize, CobsError> {
    let mut read = 0usize;
    let mut write = 0usize;
    while read < frame.len() {
        let code = frame[read];
        if code == 0 {
            return Err(CobsError::ZeroInFrame);
        }
        let piece_end = read + code as usize;
        if piece_end > frame.len() {
            return Err(CobsError::Truncated);
        }
        read += 1;
        while read < piece_end {
            let byte = frame[read];
            if byte == 0 {
                return Err(CobsError::ZeroInFrame);
            }
            frame[write] = byte;
            write += 1;
            read += 1;
        }
        // A piece shorter than 254 bytes stood before a zero, unless it is the last piece.
        if code != 0xFF && read < frame.len() {
            frame[write] = 0;
            write += 1;
        }
    }
    Ok(write)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip(payload: &[u8]) -> Vec<u8> {
        let mut encoded = vec![0u8; max_encoded_len(payload.len())];
        let n = encode(payload, &mut encoded).unwrap();
        encoded.truncate(n);
        assert!(
            !encoded.contains(&0),
            "encoded frame must hold no zero: {encoded:?}"
        );
        let mut copy = encoded.clone();
        let len = decode_in_place(&mut copy).unwrap();
        assert_eq!(&copy[..len], payload);
        encoded
    }

    #[test]
    fn known_vectors_encode_as_in_the_cobs_paper() {
        assert_eq!(round_trip(&[]), vec![0x01]);
        assert_eq!(round_trip(&[0x00]), vec![0x01, 0x01]);
        assert_eq!(round_trip(&[0x00, 0x00]), vec![0x01, 0x01, 0x01]);
        assert_eq!(
            round_trip(&[0x11, 0x22, 0x00, 0x33]),
            vec![0x03, 0x11, 0x22, 0x02, 0x33]
        );
        assert_eq!(
            round_trip(&[0x11, 0x00, 0x00, 0x00]),
            vec![0x02, 0x11, 0x01, 0x01, 0x01]
        );
    }

    #[test]
    fn runs_of_254_nonzero_bytes_split_without_a_phantom_zero() {
        let payload: Vec<u8> = (0..254u32).map(|i| (i % 255 + 1) as u8).collect();
        let encoded = round_trip(&payload);
        assert_eq!(encoded[0], 0xFF);
        assert_eq!(encoded.len(), 256);
        let longer: Vec<u8> = (0..600u32).map(|i| (i % 7 + 1) as u8).collect();
        round_trip(&longer);
        let mut mixed = longer.clone();
        mixed[253] = 0;
        mixed[508] = 0;
        round_trip(&mixed);
    }

    #[test]
    fn malformed_frames_are_rejected() {
        assert_eq!(
            decode_in_place(&mut [0x05, 0x11, 0x22]),
            Err(CobsError::Truncated)
        );
        assert_eq!(
            decode_in_place(&mut [0x03, 0x11, 0x00]),
            Err(CobsError::ZeroInFrame)
        );
        assert_eq!(decode_in_place(&mut [0x00]), Err(CobsError::ZeroInFrame));
    }

    #[test]
    fn encode_reports_a_small_buffer() {
        let mut out = [0u8; 3];
        assert_eq!(encode(&[1, 2, 3, 4], &mut out), Err(CobsError::BufferTooSmall));
        assert_eq!(encode(&[0, 0, 0], &mut out), Err(CobsError::BufferTooSmall));
    }
}
