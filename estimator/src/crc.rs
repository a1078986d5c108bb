//! CRC-32 (IEEE 802.3, as zlib and PNG compute it), written out bit by bit: no table, so it costs a few dozen bytes
//! of flash. Parameters: polynomial 0x04C11DB7 reflected (0xEDB88320), initial value 0xFFFFFFFF, input and output
//! reflected, final XOR 0xFFFFFFFF. Check value: `crc32(b"123456789") == 0xCBF43926`.

/// The reflected IEEE polynomial.
const POLY_REFLECTED: u32 = 0xEDB8_8320;

/// The CRC-32 of `bytes` (IEEE, reflected, as `zlib.crc32`).
pub fn crc32(bytes: &[u8]) -> u32 {
    !bytes
        .iter()
        .fold(0xFFFF_FFFF_u32, |register, &byte| crc32_update(register, byte))
}

/// Feeds one byte into a running CRC-32 register: start from `0xFFFF_FFFF`, feed every byte, and the CRC is the
/// register inverted (`!register`). For checksums over data that arrives in pieces (a firmware's update chunks).
pub fn crc32_update(register: u32, byte: u8) -> u32 {
    let mut crc = register ^ u32::from(byte);
    for _ in 0..8 {
        // Shift right; if the bit shifted out was 1, XOR the polynomial in.
        let mask = (crc & 1).wrapping_neg();
        crc = (crc >> 1) ^ (POLY_REFLECTED & mask);
    }
    crc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value_matches_the_crc32_catalogue() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn empty_input_and_single_bytes_match_zlib() {
        // zlib.crc32(b"") == 0, zlib.crc32(b"a") == 0xe8b7be43, zlib.crc32(b"\x00") == 0xd202ef8d
        assert_eq!(crc32(b""), 0);
        assert_eq!(crc32(b"a"), 0xE8B7_BE43);
        assert_eq!(crc32(&[0]), 0xD202_EF8D);
    }

    #[test]
    fn every_single_bit_flip_changes_the_crc() {
        let data = *b"insideout weight blob";
        let reference = crc32(&data);
        for byte in 0..data.len() {
            for bit in 0..8 {
                let mut flipped = data;
                flipped[byte] ^= 1 << bit;
                assert_ne!(crc32(&flipped), reference, "byte {byte} bit {bit}");
            }
        }
    }
}
