//! The blob body is plain postcard: postcard itself (with serde) decodes it to the same values, and the crate's
//! hand-written reader accepts exactly the varints postcard accepts.

mod common;

use common::*;
use estimator::{blob, BlobError, Provenance};
use serde::Deserialize;

/// The v1 body as a serde struct, in `BLOB.md` order (heapless vectors: no allocator needed).
#[derive(Deserialize)]
struct WireV1 {
    sensory_set: u8,
    inputs: u32,
    hidden: u32,
    input_min: heapless::Vec<f32, 12>,
    input_max: heapless::Vec<f32, 12>,
    target_min_rad: f32,
    target_max_rad: f32,
    w1: heapless::Vec<f32, 1024>,
    b1: heapless::Vec<f32, 64>,
    w2: heapless::Vec<f32, 64>,
    b2: f32,
    provenance: Provenance,
}

#[test]
fn postcard_decodes_the_golden_body_to_the_formula_values() {
    let bytes = std::fs::read(GOLDEN_PATH).unwrap();
    let body = &bytes[blob::HEADER_LEN..bytes.len() - blob::CRC_LEN];
    let (wire, rest): (WireV1, &[u8]) = postcard::take_from_bytes(body).unwrap();
    assert!(rest.is_empty());
    let w = golden_weights();
    assert_eq!((wire.sensory_set, wire.inputs, wire.hidden), (1, 6, 15));
    assert_eq!(&wire.input_min[..], &w.input_min[..]);
    assert_eq!(&wire.input_max[..], &w.input_max[..]);
    assert_eq!(
        (wire.target_min_rad, wire.target_max_rad),
        (GOLDEN_TARGET_MIN_RAD, GOLDEN_TARGET_MAX_RAD)
    );
    assert_eq!(&wire.w1[..], &w.w1[..]);
    assert_eq!(&wire.b1[..], &w.b1[..]);
    assert_eq!(&wire.w2[..], &w.w2[..]);
    assert_eq!(wire.b2, GOLDEN_B2);
    assert_eq!(wire.provenance, golden_provenance());
}

/// Whether the crate's reader takes `varint` as the `hidden` field (it then fails later, on the dimensions).
fn reader_accepts_as_hidden(varint: &[u8]) -> bool {
    let golden = std::fs::read(GOLDEN_PATH).unwrap();
    let mut b = golden[..7].to_vec();
    b.extend_from_slice(varint);
    b.extend_from_slice(&golden[8..]);
    reseal(&mut b);
    !matches!(blob::inspect(&b), Err(BlobError::Malformed { field: "hidden" }))
}

#[test]
fn varint_edge_cases_are_accepted_exactly_when_postcard_accepts_them() {
    let cases: [&[u8]; 8] = [
        &[0x0F],                               // 15
        &[0x8F, 0x00],                         // 15, not canonical
        &[0xFF, 0xFF, 0xFF, 0xFF, 0x0F],       // u32::MAX
        &[0xFF, 0xFF, 0xFF, 0xFF, 0x10],       // 2^32: too wide
        &[0x80, 0x80, 0x80, 0x80, 0x80, 0x00], // six bytes
        &[0x80, 0x80, 0x80, 0x80, 0x7F],       // bits beyond 32
        &[0x81, 0x01],                         // 129
        &[0xE5, 0x8E, 0x26],                   // 624 485
    ];
    for varint in cases {
        let mut tail = varint.to_vec();
        tail.extend_from_slice(&[0; 8]); // what follows in a blob
        let postcard_ok = postcard::take_from_bytes::<u32>(&tail).is_ok();
        let ours = reader_accepts_as_hidden(varint);
        assert_eq!(ours, postcard_ok, "varint {varint:02X?}");
    }
}
