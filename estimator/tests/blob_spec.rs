//! `BLOB.md` against the crate: the size formula as the page writes it, evaluated here and compared with
//! `max_encoded_len` and the encoder; the figures the page quotes; the varint widths and the range rule it states;
//! the rational tanh as the page describes it (against the network's tanh, bit for bit) and its coefficients; the
//! signal → CSV column table; the field table in one piece. Editing the page or the code so that they disagree
//! fails one of these tests.

mod common;

use common::*;
use estimator::blob::{self, PROVENANCE_MAX_LEN};
use estimator::math::{RATIONAL_CLAMP, RATIONAL_P, RATIONAL_Q};
use estimator::{BlobError, Model, Provenance, Signal, StopReason};

const BLOB_MD: &str = include_str!("../BLOB.md");

/// Offsets of a 6-15-1 blob (`BLOB.md`, "Worked example").
const OFF_INPUTS: usize = 6;
const OFF_INPUT_MIN_LEN: usize = 8;
const OFF_INPUT_MIN: usize = 9;
const OFF_INPUT_MAX: usize = 34;

/// `text` with every run of whitespace (line breaks included) made one space, for phrases that wrap.
fn flat(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The text of the "Sizes" section.
fn sizes_section() -> &'static str {
    let start = BLOB_MD.find("## Sizes").expect("BLOB.md has a Sizes section");
    let rest = &BLOB_MD[start + 2..];
    &rest[..rest.find("\n## ").unwrap_or(rest.len())]
}

/// The right-hand side of the `len = …` line of the Sizes section.
fn formula_text() -> &'static str {
    let line = sizes_section()
        .lines()
        .find(|l| l.trim_start().starts_with("len = "))
        .expect("the Sizes section states `len = …`");
    line.trim_start().trim_start_matches("len = ")
}

/// The integer right after the first occurrence of `prefix` in `text`.
fn number_after(text: &str, prefix: &str) -> usize {
    let at = text
        .find(prefix)
        .unwrap_or_else(|| panic!("BLOB.md no longer says {prefix:?}"));
    let digits: String = text[at + prefix.len()..]
        .chars()
        .take_while(|c| c.is_ascii_digit())
        .collect();
    digits
        .parse()
        .unwrap_or_else(|_| panic!("no number after {prefix:?} in BLOB.md"))
}

/// The values of the formula's variables.
#[derive(Clone, Copy)]
struct Vars {
    r: usize,
    h: usize,
    p: usize,
    f: usize,
}

/// Bytes of the minimal LEB128 varint of `n`.
fn varint_len(n: usize) -> usize {
    let mut len = 1;
    let mut rest = n >> 7;
    while rest != 0 {
        len += 1;
        rest >>= 7;
    }
    len
}

/// Evaluates the formula's grammar: sum = product ('+' product)*; product = atom ('·' atom)*;
/// atom = number | R | H | P | F | varint '(' sum ')' | '(' sum ')'. Spaces are ignored.
struct Evaluator<'a> {
    rest: &'a str,
    vars: Vars,
}

impl Evaluator<'_> {
    fn eat(&mut self, token: &str) -> bool {
        self.rest = self.rest.trim_start();
        match self.rest.strip_prefix(token) {
            Some(rest) => {
                self.rest = rest;
                true
            }
            None => false,
        }
    }

    fn sum(&mut self) -> usize {
        let mut v = self.product();
        while self.eat("+") {
            v += self.product();
        }
        v
    }

    fn product(&mut self) -> usize {
        let mut v = self.atom();
        while self.eat("·") {
            v *= self.atom();
        }
        v
    }

    fn atom(&mut self) -> usize {
        if self.eat("varint(") {
            let v = self.sum();
            assert!(self.eat(")"), "unbalanced varint( in {:?}", formula_text());
            return varint_len(v);
        }
        if self.eat("(") {
            let v = self.sum();
            assert!(self.eat(")"), "unbalanced ( in {:?}", formula_text());
            return v;
        }
        for (name, value) in [
            ("R", self.vars.r),
            ("H", self.vars.h),
            ("P", self.vars.p),
            ("F", self.vars.f),
        ] {
            if self.eat(name) {
                return value;
            }
        }
        let digits: String = self.rest.chars().take_while(|c| c.is_ascii_digit()).collect();
        assert!(!digits.is_empty(), "cannot read the formula at {:?}", self.rest);
        self.rest = &self.rest[digits.len()..];
        digits.parse().unwrap()
    }
}

/// BLOB.md's size formula, evaluated as written there.
fn documented_len(vars: Vars) -> usize {
    let mut e = Evaluator {
        rest: formula_text(),
        vars,
    };
    let v = e.sum();
    assert!(e.rest.trim().is_empty(), "formula not fully read: {:?}", e.rest);
    v
}

/// The documented range of P, the provenance's length ("P, the provenance, is 22 to 55 bytes").
fn documented_provenance_range() -> (usize, usize) {
    let text = flat(sizes_section());
    let min = number_after(&text, "the provenance, is ");
    let max = number_after(&text, &format!("the provenance, is {min} to "));
    (min, max)
}

/// The documented filter length F of version 2 ("F is 0 for version 1 and 12 for version 2").
fn documented_filter_len() -> usize {
    number_after(&flat(sizes_section()), "F is 0 for version 1 and ")
}

#[test]
fn the_documented_formula_is_max_encoded_len() {
    let (_, p_max) = documented_provenance_range();
    assert_eq!(p_max, PROVENANCE_MAX_LEN);
    let f = documented_filter_len();
    assert_eq!(f, blob::INPUT_FILTER_LEN);
    // Every varint width the dimensions and H·R reach (1 to 3 bytes) for the sets' input counts and others.
    let hidden = (1..=300).chain([1_000, 1_365, 1_366, 1_367, 2_000, 16_384, 200_000]);
    for h in hidden {
        for r in [1, 4, 6, 12, 127, 128, 200] {
            let vars = Vars { r, h, p: p_max, f };
            assert_eq!(
                documented_len(vars),
                blob::max_encoded_len(r, h),
                "BLOB.md's formula and max_encoded_len disagree for {r}-{h}-1"
            );
        }
    }
}

#[test]
fn the_documented_6_15_1_figures_follow_from_the_formula() {
    let text = &flat(sizes_section());
    let (p_min, p_max) = documented_provenance_range();
    let f = documented_filter_len();
    let len = |p, f| documented_len(Vars { r: 6, h: 15, p, f });

    let max_unfiltered = number_after(text, "at most ");
    let max_filtered = number_after(
        text,
        &format!("at most {max_unfiltered} bytes without a filter and "),
    );
    assert_eq!(max_unfiltered, len(p_max, 0));
    assert_eq!(max_filtered, len(p_max, f));
    assert_eq!(max_filtered, blob::max_encoded_len(6, 15));
    assert_eq!(
        number_after(text, "`max_encoded_len(6, 15)` = "),
        blob::max_encoded_len(6, 15)
    );
    assert_eq!((max_unfiltered, max_filtered), (612, 624));

    let least = number_after(text, "at least ");
    assert_eq!(least, len(p_min, 0));
    assert_eq!(
        number_after(text, &format!("at least {least} bytes (P = ")),
        p_min
    );

    let golden_p = number_after(text, "with the golden provenance (P = ");
    let golden = number_after(text, "For 6-15-1: ");
    let golden_v2 = number_after(
        text,
        &format!("(P = {golden_p}: `tests/fixtures/golden-v1.blob`), "),
    );
    assert_eq!(golden, len(golden_p, 0));
    assert_eq!(golden_v2, len(golden_p, f));
    assert_eq!(std::fs::read(GOLDEN_PATH).unwrap().len(), golden);
    assert_eq!(std::fs::read(GOLDEN_V2_PATH).unwrap().len(), golden_v2);
}

#[test]
fn the_encoder_reaches_the_documented_maximum_and_minimum() {
    let w = golden_weights();
    let longest = Provenance {
        seed: u64::MAX,
        plant_preset: Provenance::preset_label("sixteen-bytes-ok").unwrap(),
        epochs_run: u32::MAX,
        best_epoch: u32::MAX,
        stop_reason: StopReason::ValidationFail,
        ..golden_provenance()
    };
    let shortest = Provenance {
        seed: 0,
        plant_preset: Provenance::preset_label("").unwrap(),
        epochs_run: 0,
        best_epoch: 0,
        ..golden_provenance()
    };
    let (p_min, p_max) = documented_provenance_range();
    let f = documented_filter_len();
    let len = |p, f| documented_len(Vars { r: 6, h: 15, p, f });
    let filter = golden_input_filter();
    assert_eq!(encode_vec(GOLDEN_SET, &w.view(), &longest).len(), len(p_max, 0));
    assert_eq!(
        encode_vec_filtered(GOLDEN_SET, &w.view(), &longest, &filter).len(),
        len(p_max, f)
    );
    assert_eq!(encode_vec(GOLDEN_SET, &w.view(), &shortest).len(), len(p_min, 0));
}

/// The golden blob with `inputs` (one byte, `06`) replaced by `varint` and the CRC re-sealed.
fn with_inputs_varint(varint: &[u8]) -> Vec<u8> {
    let b = std::fs::read(GOLDEN_PATH).unwrap();
    let mut out = b[..OFF_INPUTS].to_vec();
    out.extend_from_slice(varint);
    out.extend_from_slice(&b[OFF_INPUTS + 1..]);
    reseal(&mut out);
    out
}

#[test]
fn dimensions_and_lengths_are_u32_varints_of_at_most_five_bytes() {
    let golden: Model<6, 32> = blob::decode(&std::fs::read(GOLDEN_PATH).unwrap()).unwrap();
    // Non-minimal within five bytes: the same network.
    for form in [&[0x86, 0x00][..], &[0x86, 0x80, 0x80, 0x80, 0x00]] {
        let model: Model<6, 32> = blob::decode(&with_inputs_varint(form)).unwrap();
        assert_eq!(model, golden, "inputs as {form:02X?}");
    }
    // A fifth byte above 0x0F, a continuation bit on the fifth byte, six bytes (what a 64-bit usize would allow).
    for form in [
        &[0x86, 0x80, 0x80, 0x80, 0x10][..],
        &[0x86, 0x80, 0x80, 0x80, 0x80, 0x00],
    ] {
        assert_eq!(
            blob::decode::<6, 32>(&with_inputs_varint(form)).unwrap_err(),
            BlobError::Malformed { field: "inputs" },
            "inputs as {form:02X?}"
        );
    }
    // A sequence length read the same way.
    let b = std::fs::read(GOLDEN_PATH).unwrap();
    let mut six = b[..OFF_INPUT_MIN_LEN].to_vec();
    six.extend_from_slice(&[0x86, 0x80, 0x80, 0x80, 0x80, 0x00]);
    six.extend_from_slice(&b[OFF_INPUT_MIN_LEN + 1..]);
    reseal(&mut six);
    assert_eq!(
        blob::decode::<6, 32>(&six).unwrap_err(),
        BlobError::Malformed { field: "input_min" }
    );
    assert!(flat(BLOB_MD).contains(
        "`inputs`, `hidden`, the count of every `seq<f32>` and the byte count of the `str` are read as **u32** varints"
    ));
}

/// The golden blob with input 0's range set to [`min`, `max`].
fn with_input_range(min: f32, max: f32) -> Vec<u8> {
    let mut b = std::fs::read(GOLDEN_PATH).unwrap();
    b[OFF_INPUT_MIN..OFF_INPUT_MIN + 4].copy_from_slice(&min.to_le_bytes());
    b[OFF_INPUT_MAX..OFF_INPUT_MAX + 4].copy_from_slice(&max.to_le_bytes());
    reseal(&mut b);
    b
}

#[test]
fn the_range_rule_is_what_blob_md_says() {
    let refused = BlobError::InvalidRange {
        field: "input_range",
        index: 0,
    };
    // Accepted: the widest range (w = f32::MAX, g subnormal but positive) and a narrow one whose gain is finite.
    for (min, max) in [(0.0, f32::MAX), (-f32::MAX / 2.0, f32::MAX / 2.0), (0.0, 1e-38)] {
        assert!(
            blob::decode::<6, 32>(&with_input_range(min, max)).is_ok(),
            "[{min:e}, {max:e}]"
        );
    }
    // Refused: empty, reversed, w overflowing (2 / ∞ = 0 would be finite), g overflowing (a subnormal width).
    for (min, max) in [(1.0, 1.0), (1.0, 0.0), (-3e38, 3e38), (0.0, 1e-39)] {
        assert_eq!(
            blob::decode::<6, 32>(&with_input_range(min, max)).unwrap_err(),
            refused,
            "[{min:e}, {max:e}]"
        );
        assert_eq!(blob::inspect(&with_input_range(min, max)).unwrap_err(), refused);
    }
    for quoted in [
        "[−3e38, 3e38] is refused",
        "[0, 1e-39] is refused",
        "[0, `f32::MAX`]",
    ] {
        assert!(
            flat(BLOB_MD).contains(quoted),
            "BLOB.md no longer says {quoted:?}"
        );
    }
}

/// The hexadecimal f32 bit patterns of the table row of BLOB.md that starts with `row`.
fn hex_row(row: &str) -> Vec<u32> {
    let line = BLOB_MD
        .lines()
        .map(str::trim)
        .find(|l| l.starts_with(row))
        .unwrap_or_else(|| panic!("BLOB.md has no row {row:?}"));
    line.split('`')
        .filter_map(|cell| cell.strip_prefix("0x"))
        .map(|hex| u32::from_str_radix(hex, 16).unwrap())
        .collect()
}

#[test]
fn the_rational_tanh_coefficients_are_the_crates() {
    let bits = |c: [f32; 5]| c.map(f32::to_bits).to_vec();
    assert_eq!(hex_row("| pₖ |"), bits(RATIONAL_P));
    assert_eq!(hex_row("| qₖ |"), bits(RATIONAL_Q));
    assert_eq!(RATIONAL_CLAMP, 9.0);
    assert!(flat(BLOB_MD).contains("if `|x| > 9` the result is `1` for x > 0 and `−1` otherwise"));
}

#[test]
fn the_csv_column_table_is_the_crates() {
    for signal in Signal::ALL {
        let row_start = format!("| {} |", signal.paper_name());
        let row = BLOB_MD
            .lines()
            .find(|l| l.starts_with(&row_start))
            .unwrap_or_else(|| panic!("BLOB.md has no CSV row for {}", signal.paper_name()));
        assert!(
            row.trim_end()
                .ends_with(&format!("| `{}` |", signal.column_name())),
            "{row}"
        );
    }
    assert!(flat(BLOB_MD).contains(&format!("is the column `{}`", estimator::JOINT_ANGLE_COLUMN)));
}

#[test]
fn the_field_table_is_one_table() {
    let start = BLOB_MD.find("| 1 | `sensory_set` |").expect("field 1");
    let end = BLOB_MD.find("| 24 | `input_lowpass_alpha` |").expect("field 24");
    let table = &BLOB_MD[start..end];
    assert!(!table.contains("\n\n"), "a blank line splits the field table");
    for n in 2..=24 {
        assert!(
            table.contains(&format!("\n| {n} | `")) || n == 24,
            "field {n} is not a row of the table"
        );
    }
}

/// The rational tanh as BLOB.md ("tanh, exactly") describes it, with `p` and `q` the coefficients of its table.
fn tanh_as_documented(x: f32, p: [f32; 5], q: [f32; 5]) -> f32 {
    let ([p0, p1, p2, p3, p4], [q0, q1, q2, q3, q4]) = (p, q);
    if x.abs() > 9.0 {
        return if x > 0.0 { 1.0 } else { -1.0 };
    }
    let s = x * x;
    let p = (((p4 * s + p3) * s + p2) * s + p1) * s + p0;
    let q = (((q4 * s + q3) * s + q2) * s + q1) * s + q0;
    (x * p) / q
}

#[test]
fn the_documented_tanh_is_the_networks_tanh() {
    let table = |row: &str| {
        let bits = hex_row(row);
        [0, 1, 2, 3, 4].map(|k| f32::from_bits(bits[k]))
    };
    let (p, q) = (table("| pₖ |"), table("| qₖ |"));
    let same = |x: f32| {
        let (documented, crate_tanh) = (tanh_as_documented(x, p, q), estimator::math::tanh(x));
        assert!(
            documented.to_bits() == crate_tanh.to_bits() || (documented.is_nan() && crate_tanh.is_nan()),
            "tanh({x:e}): documented {documented:e}, crate {crate_tanh:e}"
        );
    };
    // Every 251st f32 bit pattern (both signs, NaNs, infinities, subnormals) and a dense grid on [−12, 12].
    for bits in (0..=u32::MAX).step_by(251) {
        same(f32::from_bits(bits));
    }
    for k in -196_608..=196_608_i32 {
        same(k as f32 / 16_384.0);
    }
    for x in [
        0.0,
        -0.0,
        f32::MIN_POSITIVE,
        9.0,
        -9.0,
        f32::INFINITY,
        f32::NEG_INFINITY,
    ] {
        same(x);
    }
    let text = flat(BLOB_MD);
    assert!(text.contains("result `x · p / q` (in this order: `(x · p) / q`)"));
    assert!(text.contains("one function for every blob and every reader"));
}

/// The text of the "Signed images" section.
fn signed_section() -> &'static str {
    let start = BLOB_MD
        .find("## Signed images")
        .expect("BLOB.md has a Signed images section");
    let rest = &BLOB_MD[start + 2..];
    &rest[..rest.find("\n## ").unwrap_or(rest.len())]
}

#[test]
fn the_signed_image_section_states_the_crates_layout_and_figures() {
    use estimator::signature::{signed_trailer_bytes, SIGNATURE_MAGIC, SIGNED_TRAILER_LEN, TRAILER_LEN};
    let text = flat(signed_section());
    let magic_hex: Vec<String> = SIGNATURE_MAGIC.iter().map(|b| format!("{b:02X}")).collect();
    assert!(
        text.contains(&format!("(`{}`)", magic_hex.join(" "))),
        "the magic's bytes"
    );
    assert!(text.contains(&format!("{TRAILER_LEN}-byte signature trailer")));
    let least = blob::HEADER_LEN + blob::CRC_LEN + TRAILER_LEN;
    assert!(
        text.contains(&format!("`len ≥ {least}`")),
        "the shortest signed image, {least}"
    );
    let max = estimator::max_encoded_len(6, 15);
    assert!(text.contains(&format!("{max} + {TRAILER_LEN} = {}", max + TRAILER_LEN)));
    assert!(text.contains(&format!("(`n + {SIGNED_TRAILER_LEN}` bytes)")));
    // The diagram's offsets: magic at n, version at n + 4, key id at n + 8, signature at n + 16, end at n + 80.
    let trailer = signed_trailer_bytes(0x0403_0201, &[0xAA; 8]);
    assert_eq!(&trailer[..4], &SIGNATURE_MAGIC);
    assert_eq!(&trailer[4..8], &[1, 2, 3, 4]);
    assert_eq!(&trailer[8..16], &[0xAA; 8]);
    let diagram = signed_section()
        .lines()
        .find(|l| l.trim_start().starts_with("0 ") && l.contains("n + 4"))
        .expect("the diagram's offset line");
    let offsets: Vec<&str> = diagram.split_whitespace().collect();
    assert_eq!(
        offsets.join(" "),
        format!("0 n n + 4 n + 8 n + {SIGNED_TRAILER_LEN} n + {TRAILER_LEN}")
    );
}
