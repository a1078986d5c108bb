//! The structured JᵀJ of engine [`JtjEngine::Structured`](super::JtjEngine::Structured).
//!
//! Row n of the Jacobian (times the target scale s) is [s·w2_j·d_nj·x̃_n (for each hidden unit j), s·h̃_n] with
//! d_nj = 1 − h_nj², x̃_n = [x_n, 1] and h̃_n = [h_n, 1]. So every entry of JᵀJ is s²·(w2 factors)·a sum that does
//! not depend on w2:
//!
//! - input-layer × input-layer: G1[(a,b),(j,k)] = Σ_n x̃_na·x̃_nb·d_nj·d_nk, for input pairs a ≤ b and unit pairs
//!   j ≤ k (both symmetric): 28 × 120 sums for R = 6, H = 15, where the upper triangle of that block holds 5 565;
//! - output-layer row × any column: G2[m, p] = Σ_n h̃_nm·L_np, with L_n = [d_nj·x̃_na …, h̃_n] the Jacobian row with
//!   s and w2 taken out.
//!
//! That is 32 × 120 + 16 × 126 = 5 856 multiply-adds a sample (padding included) instead of the 7 381 of the upper
//! triangle. Both are products of a "left" matrix (stored sample by sample) and a "right" one (stored column by
//! column, as the samples of a block give it without transposing) over the samples of a block, computed in tiles
//! of 8 × 6 sums held in registers, each a fused multiply-add chain over the block's samples in order; the tile is
//! then added to the chunk's sum. The AVX-512 and AVX2 + FMA kernels (chosen at run time) and the portable one
//! compute the same chains, so their bits agree (the portable kernel fuses with `f64::mul_add` wherever the target
//! has FMA; on an x86-64 CPU without FMA it multiplies and adds, and the last bits may differ). Every other product
//! and sum is computed as [`Mlp::forward`](crate::network::Mlp::forward) and the dense Jacobian would, unfused.

/// Rows of a tile (two 4-lane vectors).
pub(crate) const TILE_ROWS: usize = 8;
/// Columns of a tile (six broadcasts).
pub(crate) const TILE_COLS: usize = 6;
const TILE: usize = TILE_ROWS * TILE_COLS;

use crate::network::tanh;

/// The instruction set the kernels run on, detected once per engine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// x86-64 with AVX-512F (and AVX2, FMA): the tiles in 512-bit registers, several tiles at once.
    Avx512,
    /// x86-64 with AVX2 and FMA.
    Avx2Fma,
    /// Plain Rust, fused multiply-adds by `f64::mul_add`.
    PortableFused,
    /// Plain Rust, separate multiply and add (x86-64 without FMA).
    PortableUnfused,
}

impl Isa {
    /// Every instruction set, best first.
    pub const ALL: [Isa; 4] = [
        Isa::Avx512,
        Isa::Avx2Fma,
        Isa::PortableFused,
        Isa::PortableUnfused,
    ];

    /// The best instruction set of this CPU.
    pub fn detect() -> Isa {
        if Isa::Avx512.runs_here() {
            Isa::Avx512
        } else if Isa::Avx2Fma.runs_here() {
            Isa::Avx2Fma
        } else if cfg!(target_arch = "x86_64") {
            // `f64::mul_add` without FMA is a slow library call.
            Isa::PortableUnfused
        } else {
            Isa::PortableFused
        }
    }

    /// Whether this CPU runs the kernels of `self`. The portable kernels run everywhere.
    pub fn runs_here(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            let avx2_fma = std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma");
            match self {
                Isa::Avx512 => avx2_fma && std::is_x86_feature_detected!("avx512f"),
                Isa::Avx2Fma => avx2_fma,
                Isa::PortableFused | Isa::PortableUnfused => true,
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            matches!(self, Isa::PortableFused | Isa::PortableUnfused)
        }
    }

    /// Name, as printed by benchmarks (and read by [`Isa::from_name`]).
    pub fn name(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx2Fma => "avx2+fma",
            Isa::PortableFused => "portable (fused)",
            Isa::PortableUnfused => "portable (unfused)",
        }
    }

    /// The instruction set of a [`name`](Isa::name), spaces or hyphens alike.
    pub fn from_name(name: &str) -> Option<Isa> {
        let wanted = name.replace('-', " ");
        Isa::ALL.into_iter().find(|isa| isa.name() == wanted)
    }
}

fn round_up(n: usize, to: usize) -> usize {
    n.div_ceil(to) * to
}

/// Index of the pair (i, k), i ≤ k < n, in the row-major upper triangle of an n × n symmetric matrix.
fn pair(i: usize, k: usize, n: usize) -> usize {
    debug_assert!(i <= k && k < n);
    i * (2 * n - i + 1) / 2 + (k - i)
}

/// Sizes of the structured sums for R inputs and H hidden units.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Shape {
    inputs: usize,
    hidden: usize,
    params: usize,
    /// Rows of G1: pairs a ≤ b of x̃ (R + 1 entries), padded to whole tiles.
    input_pairs_padded: usize,
    /// Columns of G1: unit pairs j ≤ k, padded to whole tiles.
    unit_pairs_padded: usize,
    /// Length of a row L_n: the P parameters in their order, padded to whole tiles and to hold `tail` entries
    /// from `tail_start`.
    row_len: usize,
    /// Where h̃ starts in L_n: H·(R + 1).
    tail_start: usize,
    /// Rows of G2 (h̃): H + 1 padded to whole tiles.
    tail: usize,
}

impl Shape {
    pub(crate) fn new(inputs: usize, hidden: usize) -> Shape {
        let params = hidden * (inputs + 2) + 1;
        let tail_start = hidden * (inputs + 1);
        let tail = round_up(hidden + 1, TILE_ROWS);
        Shape {
            inputs,
            hidden,
            params,
            input_pairs_padded: round_up((inputs + 1) * (inputs + 2) / 2, TILE_ROWS),
            unit_pairs_padded: round_up(hidden * (hidden + 1) / 2, TILE_COLS),
            row_len: round_up(params.max(tail_start + tail), TILE_COLS),
            tail_start,
            tail,
        }
    }

    fn g1_len(&self) -> usize {
        self.unit_pairs_padded * self.input_pairs_padded
    }

    fn g2_len(&self) -> usize {
        self.row_len * self.tail
    }

    /// The unit j and the input a (a = R: the bias) of an input-layer parameter p < H·(R + 1).
    fn unit_and_input(&self, p: usize) -> (usize, usize) {
        let (r, h) = (self.inputs, self.hidden);
        if p < h * r {
            (p / r, p % r)
        } else {
            (p - h * r, r)
        }
    }
}

/// Where sum (row, col) of a tiled product with `col_tiles` column tiles lives.
fn tiled(row: usize, col: usize, col_tiles: usize) -> usize {
    ((row / TILE_ROWS) * col_tiles + col / TILE_COLS) * TILE + (col % TILE_COLS) * TILE_ROWS + row % TILE_ROWS
}

/// A chunk's sums, in tile layout.
#[derive(Debug, Clone)]
pub(crate) struct Sums {
    g1: Vec<f64>,
    g2: Vec<f64>,
    /// Σ_n L_n·e_n (e in rad).
    le: Vec<f64>,
    /// Σ_n e_n² (rad²).
    pub(crate) sse: f64,
}

impl Sums {
    pub(crate) fn new(shape: &Shape) -> Sums {
        Sums {
            g1: vec![0.0; shape.g1_len()],
            g2: vec![0.0; shape.g2_len()],
            le: vec![0.0; shape.row_len],
            sse: 0.0,
        }
    }

    /// Zeroes the sums.
    pub(crate) fn clear(&mut self) {
        self.g1.fill(0.0);
        self.g2.fill(0.0);
        self.le.fill(0.0);
        self.sse = 0.0;
    }

    /// Adds `other` (in that order, element by element).
    pub(crate) fn add(&mut self, other: &Sums) {
        for (a, b) in self.g1.iter_mut().zip(&other.g1) {
            *a += b;
        }
        for (a, b) in self.g2.iter_mut().zip(&other.g2) {
            *a += b;
        }
        for (a, b) in self.le.iter_mut().zip(&other.le) {
            *a += b;
        }
        self.sse += other.sse;
    }

    /// Writes the upper triangle of JᵀJ (column-major P × P, `jtj[q·P + p]` for p ≤ q) and Jᵀe from the sums, for
    /// output weights `w2` and target scale `scale`.
    pub(crate) fn assemble(&self, shape: &Shape, w2: &[f64], scale: f64, jtj: &mut [f64], jte: &mut [f64]) {
        let (r, h, p_len) = (shape.inputs, shape.hidden, shape.params);
        let factor = |p: usize| {
            if p < shape.tail_start {
                scale * w2[shape.unit_and_input(p).0]
            } else {
                scale
            }
        };
        let g1_cols = shape.unit_pairs_padded / TILE_COLS;
        let g2_cols = shape.row_len / TILE_COLS;
        for q in 0..p_len {
            let fq = factor(q);
            for p in 0..=q {
                let sum = if q < shape.tail_start {
                    let (jp, ap) = shape.unit_and_input(p);
                    let (jq, aq) = shape.unit_and_input(q);
                    let units = pair(jp.min(jq), jp.max(jq), h);
                    let inputs = pair(ap.min(aq), ap.max(aq), r + 1);
                    self.g1[tiled(inputs, units, g1_cols)]
                } else {
                    self.g2[tiled(q - shape.tail_start, p, g2_cols)]
                };
                jtj[q * p_len + p] = factor(p) * fq * sum;
            }
            jte[q] = fq * self.le[q];
        }
    }
}

/// x̃_a·x̃_b for the pairs a ≤ b of every sample of `x` (len × R, sample by sample), `input_pairs_padded` a sample:
/// the left factor of G1, computed once per training.
pub(crate) fn input_pairs(shape: &Shape, x: &[f64]) -> Vec<f64> {
    let (r, ipp) = (shape.inputs, shape.input_pairs_padded);
    let len = x.len() / r.max(1);
    let mut pairs = vec![0.0; len * ipp];
    let mut augmented = vec![1.0; r + 1];
    for (xn, ip) in x.chunks_exact(r).zip(pairs.chunks_exact_mut(ipp)) {
        augmented[..r].copy_from_slice(xn);
        let mut idx = 0;
        for a in 0..=r {
            for c in a..=r {
                ip[idx] = augmented[a] * augmented[c];
                idx += 1;
            }
        }
    }
    pairs
}

/// A chunk's block buffers, allocated once per training. The left factor of each product is stored sample by
/// sample (`rows × width`), the right one column by column (`width × rows`, what the samples give across a block
/// without transposing).
#[derive(Debug, Clone)]
pub(crate) struct Block {
    rows: usize,
    /// d_j·d_k for unit pairs j ≤ k, column by column.
    unit_pairs: Vec<f64>,
    /// h̃_n, sample by sample.
    tail: Vec<f64>,
    /// L_n, column by column.
    left: Vec<f64>,
    /// e_n (rad).
    errors: Vec<f64>,
    /// The network's outputs (normalised).
    outputs: Vec<f64>,
    /// d_nj, unit by unit.
    slopes: Vec<f64>,
}

impl Block {
    pub(crate) fn new(shape: &Shape, rows: usize) -> Block {
        Block {
            rows,
            unit_pairs: vec![0.0; shape.unit_pairs_padded * rows],
            tail: vec![0.0; rows * shape.tail],
            left: vec![0.0; shape.row_len * rows],
            errors: vec![0.0; rows],
            outputs: vec![0.0; rows],
            slopes: vec![0.0; shape.hidden * rows],
        }
    }
}

/// One chunk's training samples: their [`input_pairs`], inputs (column by column: input i of sample n at
/// `columns[i·column_stride + n]`), normalised targets, cached hidden activations (unit by unit,
/// `hidden[j·len + n]`).
pub(crate) struct ChunkData<'a> {
    pub(crate) input_pairs: &'a [f64],
    pub(crate) columns: &'a [f64],
    pub(crate) column_stride: usize,
    pub(crate) t: &'a [f64],
    pub(crate) hidden: &'a [f64],
}

/// Sums the chunk's G1, G2, Σ L·e and SSE into `sums` (cleared first), block by block.
pub(crate) fn accumulate_chunk(
    isa: Isa,
    shape: &Shape,
    params: &[f64],
    scale: f64,
    data: ChunkData<'_>,
    block: &mut Block,
    sums: &mut Sums,
) {
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Isa::Avx512` is only chosen on CPUs with AVX-512F, AVX2 and FMA (`Engine::with_isa` asserts it).
        Isa::Avx512 => unsafe { accumulate_chunk_avx512(shape, params, scale, data, block, sums) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Isa::Avx2Fma` is only chosen on CPUs with AVX2 and FMA.
        Isa::Avx2Fma => unsafe { accumulate_chunk_avx2(shape, params, scale, data, block, sums) },
        _ => accumulate_chunk_body(isa, shape, params, scale, data, block, sums),
    }
}

/// `unsafe fn $name(args) { $body(…) }` compiled with the target features `$features`: a body marked
/// `#[inline(always)]` is then vectorised for them.
#[cfg(target_arch = "x86_64")]
macro_rules! with_features {
    ($features:literal, fn $name:ident($($arg:ident: $ty:ty),*) $(-> $ret:ty)? = $body:expr) => {
        #[target_feature(enable = $features)]
        unsafe fn $name($($arg: $ty),*) $(-> $ret)? {
            $body
        }
    };
}
#[cfg(target_arch = "x86_64")]
pub(crate) use with_features;

#[cfg(target_arch = "x86_64")]
with_features!("avx512f,avx2,fma", fn accumulate_chunk_avx512(
    shape: &Shape, params: &[f64], scale: f64, data: ChunkData<'_>, block: &mut Block, sums: &mut Sums
) = accumulate_chunk_body(Isa::Avx512, shape, params, scale, data, block, sums));

#[cfg(target_arch = "x86_64")]
with_features!("avx2,fma", fn accumulate_chunk_avx2(
    shape: &Shape, params: &[f64], scale: f64, data: ChunkData<'_>, block: &mut Block, sums: &mut Sums
) = accumulate_chunk_body(Isa::Avx2Fma, shape, params, scale, data, block, sums));

#[inline(always)]
fn accumulate_chunk_body(
    isa: Isa,
    shape: &Shape,
    params: &[f64],
    scale: f64,
    data: ChunkData<'_>,
    block: &mut Block,
    sums: &mut Sums,
) {
    let (r, h) = (shape.inputs, shape.hidden);
    let (ipp, row_len, tail_start, tail) = (
        shape.input_pairs_padded,
        shape.row_len,
        shape.tail_start,
        shape.tail,
    );
    let w2 = &params[tail_start..tail_start + h];
    let b2 = params[tail_start + h];
    let len = data.t.len();
    let cap = block.rows;
    sums.clear();
    let mut sse = 0.0;
    let mut k0 = 0;
    while k0 < len {
        let rows = cap.min(len - k0);
        let hidden = |j: usize| &data.hidden[j * len + k0..j * len + k0 + rows];
        let y = &mut block.outputs[..rows];
        y.fill(b2);
        for (j, &w) in w2.iter().enumerate() {
            for (yn, &hn) in y.iter_mut().zip(hidden(j)) {
                *yn += w * hn;
            }
        }
        for ((e, &yn), &tn) in block.errors.iter_mut().zip(y.iter()).zip(&data.t[k0..k0 + rows]) {
            *e = scale * (tn - yn);
            sse += *e * *e;
        }
        for j in 0..h {
            for (d, &hn) in block.slopes[j * cap..j * cap + rows].iter_mut().zip(hidden(j)) {
                *d = 1.0 - hn * hn;
            }
        }
        let slopes = |j: usize| &block.slopes[j * cap..j * cap + rows];
        let mut idx = 0;
        for j in 0..h {
            for k in j..h {
                let column = &mut block.unit_pairs[idx * cap..idx * cap + rows];
                for ((slot, &dj), &dk) in column.iter_mut().zip(slopes(j)).zip(slopes(k)) {
                    *slot = dj * dk;
                }
                idx += 1;
            }
        }
        for j in 0..h {
            for i in 0..r {
                let from = i * data.column_stride + k0;
                let p = j * r + i;
                let column = &mut block.left[p * cap..p * cap + rows];
                for ((slot, &dj), &xi) in column
                    .iter_mut()
                    .zip(slopes(j))
                    .zip(&data.columns[from..from + rows])
                {
                    *slot = dj * xi;
                }
            }
            block.left[(h * r + j) * cap..(h * r + j) * cap + rows].copy_from_slice(slopes(j));
            block.left[(tail_start + j) * cap..(tail_start + j) * cap + rows].copy_from_slice(hidden(j));
        }
        block.left[(tail_start + h) * cap..(tail_start + h) * cap + rows].fill(1.0);
        let transposed = match isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Isa::Avx512` is only chosen on CPUs with AVX-512F.
            Isa::Avx512 => unsafe {
                tail_rows_avx512(&mut block.tail, data.hidden, (len, k0, rows), h, tail)
            },
            _ => 0,
        };
        for b in transposed..rows {
            let row = &mut block.tail[b * tail..(b + 1) * tail];
            for (j, slot) in row[..h].iter_mut().enumerate() {
                *slot = data.hidden[j * len + k0 + b];
            }
            row[h] = 1.0;
        }
        let g1 = TileProduct {
            a: &data.input_pairs[k0 * ipp..(k0 + rows) * ipp],
            a_stride: ipp,
            b: &block.unit_pairs,
            b_k_stride: 1,
            b_col_stride: cap,
            k_len: rows,
            row_tiles: ipp / TILE_ROWS,
            col_tiles: shape.unit_pairs_padded / TILE_COLS,
        };
        tiles(isa, g1, &mut sums.g1);
        let g2 = TileProduct {
            a: &block.tail,
            a_stride: tail,
            b: &block.left,
            b_k_stride: 1,
            b_col_stride: cap,
            k_len: rows,
            row_tiles: tail / TILE_ROWS,
            col_tiles: row_len / TILE_COLS,
        };
        tiles(isa, g2, &mut sums.g2);
        let (le, errors) = (&mut sums.le[..shape.params], &block.errors[..rows]);
        match isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Isa::Avx512` is only chosen on CPUs with AVX-512F.
            Isa::Avx512 => unsafe { errors_times_left_avx512(le, &block.left, cap, errors) },
            _ => errors_times_left(le, &block.left, cap, errors),
        }
        k0 += rows;
    }
    sums.sse = sse;
}

/// `le[p] += left[p·cap + b]·e[b]` for every b in order (each sum its own chain, eight at a time).
#[inline(always)]
fn errors_times_left(le: &mut [f64], left: &[f64], cap: usize, errors: &[f64]) {
    const LANES: usize = 8;
    let mut p0 = 0;
    while p0 < le.len() {
        let lanes = LANES.min(le.len() - p0);
        let mut acc = [0.0f64; LANES];
        acc[..lanes].copy_from_slice(&le[p0..p0 + lanes]);
        if lanes == LANES {
            let columns: [&[f64]; LANES] =
                core::array::from_fn(|l| &left[(p0 + l) * cap..(p0 + l) * cap + errors.len()]);
            for (b, &e) in errors.iter().enumerate() {
                for l in 0..LANES {
                    acc[l] += columns[l][b] * e;
                }
            }
        } else {
            for (l, a) in acc[..lanes].iter_mut().enumerate() {
                let column = &left[(p0 + l) * cap..(p0 + l) * cap + errors.len()];
                for (&v, &e) in column.iter().zip(errors) {
                    *a += v * e;
                }
            }
        }
        le[p0..p0 + lanes].copy_from_slice(&acc[..lanes]);
        p0 += lanes;
    }
}

/// [`errors_times_left`] on AVX-512: eight sums a vector (two vectors at once), the samples taken eight at a time and
/// transposed in registers. Each sum is the same unfused chain over the samples in order, so the bits are the same.
///
/// # Panics
/// If `left` holds fewer than `le.len()` columns of `cap` ≥ `errors.len()` samples.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn errors_times_left_avx512(le: &mut [f64], left: &[f64], cap: usize, errors: &[f64]) {
    const LANES: usize = 8;
    assert!(errors.len() <= cap && left.len() >= le.len() * cap);
    let mut p0 = 0;
    while p0 + 2 * LANES <= le.len() {
        chains_avx512::<2>(&mut le[p0..p0 + 2 * LANES], &left[p0 * cap..], cap, errors);
        p0 += 2 * LANES;
    }
    if p0 + LANES <= le.len() {
        chains_avx512::<1>(&mut le[p0..p0 + LANES], &left[p0 * cap..], cap, errors);
        p0 += LANES;
    }
    if p0 < le.len() {
        errors_times_left(&mut le[p0..], &left[p0 * cap..], cap, errors);
    }
}

/// The `8·G` chains `le[q] += left[q·cap + b]·e[b]`, q < 8·G, b in order.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
#[inline]
unsafe fn chains_avx512<const G: usize>(le: &mut [f64], left: &[f64], cap: usize, errors: &[f64]) {
    use core::arch::x86_64::*;
    assert!(le.len() == 8 * G && errors.len() <= cap && left.len() >= (8 * G - 1) * cap + errors.len());
    let (lp, l) = (le.as_mut_ptr(), left.as_ptr());
    let mut acc = [_mm512_setzero_pd(); G];
    for (g, a) in acc.iter_mut().enumerate() {
        *a = _mm512_loadu_pd(lp.add(8 * g));
    }
    let rows = errors.len();
    let mut b0 = 0;
    while b0 + 8 <= rows {
        for (g, a) in acc.iter_mut().enumerate() {
            let base = l.add(8 * g * cap + b0);
            let columns = transpose_8x8(core::array::from_fn(|q| _mm512_loadu_pd(base.add(q * cap))));
            for (m, &column) in columns.iter().enumerate() {
                *a = _mm512_add_pd(*a, _mm512_mul_pd(column, _mm512_set1_pd(errors[b0 + m])));
            }
        }
        b0 += 8;
    }
    for (b, &e) in errors.iter().enumerate().skip(b0) {
        for (g, a) in acc.iter_mut().enumerate() {
            let base = l.add(8 * g * cap + b);
            let values: [f64; 8] = core::array::from_fn(|q| *base.add(q * cap));
            *a = _mm512_add_pd(
                *a,
                _mm512_mul_pd(_mm512_loadu_pd(values.as_ptr()), _mm512_set1_pd(e)),
            );
        }
    }
    for (g, a) in acc.iter().enumerate() {
        _mm512_storeu_pd(lp.add(8 * g), *a);
    }
}

/// h̃ of the samples `k0..k0 + rows` sample by sample (`tail[b·width + j]`, zeros after the 1) from the hidden
/// activations unit by unit (`hidden[j·len + n]`), eight samples at a time by 8 × 8 transposes; returns how many
/// samples it wrote (a multiple of 8: the caller writes the rest).
///
/// # Panics
/// If the buffers are shorter than those shapes, or `width` is not a multiple of 8 above `h`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn tail_rows_avx512(
    tail: &mut [f64],
    hidden: &[f64],
    (len, k0, rows): (usize, usize, usize),
    h: usize,
    width: usize,
) -> usize {
    use core::arch::x86_64::*;
    assert!(width.is_multiple_of(8) && width > h && tail.len() >= rows * width);
    assert!(hidden.len() >= h * len && k0 + rows <= len);
    let full = rows / 8 * 8;
    let (tp, hp) = (tail.as_mut_ptr(), hidden.as_ptr());
    let (one, zero) = (_mm512_set1_pd(1.0), _mm512_setzero_pd());
    for b0 in (0..full).step_by(8) {
        for j0 in (0..width).step_by(8) {
            let unit_rows = core::array::from_fn(|q| match j0 + q {
                j if j < h => _mm512_loadu_pd(hp.add(j * len + k0 + b0)),
                j if j == h => one,
                _ => zero,
            });
            for (m, column) in transpose_8x8(unit_rows).into_iter().enumerate() {
                _mm512_storeu_pd(tp.add((b0 + m) * width + j0), column);
            }
        }
    }
    full
}

/// Rows `r[q]` of an 8 × 8 block to its columns: `out[m][q] = r[q][m]`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
#[inline]
unsafe fn transpose_8x8(r: [core::arch::x86_64::__m512d; 8]) -> [core::arch::x86_64::__m512d; 8] {
    use core::arch::x86_64::*;
    let index = |v: [i64; 8]| _mm512_loadu_si512(v.as_ptr().cast());
    let (pair_lo, pair_hi) = (
        index([0, 1, 8, 9, 4, 5, 12, 13]),
        index([2, 3, 10, 11, 6, 7, 14, 15]),
    );
    let (half_lo, half_hi) = (
        index([0, 1, 2, 3, 8, 9, 10, 11]),
        index([4, 5, 6, 7, 12, 13, 14, 15]),
    );
    // t: pairs of rows interleaved; s: quadruples; then halves.
    let t: [__m512d; 8] = core::array::from_fn(|i| {
        let (a, b) = (r[2 * (i / 2)], r[2 * (i / 2) + 1]);
        if i % 2 == 0 {
            _mm512_unpacklo_pd(a, b)
        } else {
            _mm512_unpackhi_pd(a, b)
        }
    });
    // s[0..4] from rows 0–3: columns {0,4}, {2,6}, {1,5}, {3,7}; s[4..8] the same from rows 4–7.
    let quad = |lo: __m512d, hi: __m512d, idx: __m512i| _mm512_permutex2var_pd(lo, idx, hi);
    let s = [
        quad(t[0], t[2], pair_lo),
        quad(t[0], t[2], pair_hi),
        quad(t[1], t[3], pair_lo),
        quad(t[1], t[3], pair_hi),
        quad(t[4], t[6], pair_lo),
        quad(t[4], t[6], pair_hi),
        quad(t[5], t[7], pair_lo),
        quad(t[5], t[7], pair_hi),
    ];
    [
        quad(s[0], s[4], half_lo),
        quad(s[2], s[6], half_lo),
        quad(s[1], s[5], half_lo),
        quad(s[3], s[7], half_lo),
        quad(s[0], s[4], half_hi),
        quad(s[2], s[6], half_hi),
        quad(s[1], s[5], half_hi),
        quad(s[3], s[7], half_hi),
    ]
}

/// One tiled product: Σ_k A[k, tile rows]ᵀ·B[k, tile cols] over `k_len` rows, A[k, m] at `a[k·a_stride + m]`,
/// B[k, c] at `b[k·b_k_stride + c·b_col_stride]`, into `row_tiles × col_tiles` tiles.
#[derive(Clone, Copy)]
struct TileProduct<'a> {
    a: &'a [f64],
    a_stride: usize,
    b: &'a [f64],
    b_k_stride: usize,
    b_col_stride: usize,
    k_len: usize,
    row_tiles: usize,
    col_tiles: usize,
}

/// Adds the product into every tile of `out`.
fn tiles(isa: Isa, product: TileProduct<'_>, out: &mut [f64]) {
    let p = &product;
    if p.k_len == 0 {
        return;
    }
    assert!(
        p.row_tiles * TILE_ROWS <= p.a_stride
            && p.a.len() >= (p.k_len - 1) * p.a_stride + p.row_tiles * TILE_ROWS
    );
    assert!(
        p.col_tiles > 0
            && p.b.len() > (p.k_len - 1) * p.b_k_stride + (p.col_tiles * TILE_COLS - 1) * p.b_col_stride
    );
    assert!(out.len() >= p.row_tiles * p.col_tiles * TILE);
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the asserts keep every read and write in bounds; `Avx512` is only chosen on CPUs with it.
        Isa::Avx512 => unsafe { tiles_avx512(product, out.as_mut_ptr()) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the asserts keep every read and write in bounds; `Avx2Fma` is only chosen on CPUs with both.
        Isa::Avx2Fma => unsafe { tiles_avx2(product, out.as_mut_ptr()) },
        #[cfg(not(target_arch = "x86_64"))]
        Isa::Avx512 | Isa::Avx2Fma => tiles_portable::<true>(product, out),
        Isa::PortableFused => tiles_portable::<true>(product, out),
        Isa::PortableUnfused => tiles_portable::<false>(product, out),
    }
}

fn tiles_portable<const FUSED: bool>(product: TileProduct<'_>, out: &mut [f64]) {
    let TileProduct {
        a,
        a_stride,
        b,
        b_k_stride,
        b_col_stride,
        k_len,
        row_tiles,
        col_tiles,
    } = product;
    for rt in 0..row_tiles {
        for ct in 0..col_tiles {
            let mut acc = [0.0f64; TILE];
            for k in 0..k_len {
                let ar = &a[k * a_stride + rt * TILE_ROWS..][..TILE_ROWS];
                for q in 0..TILE_COLS {
                    let bq = b[k * b_k_stride + (ct * TILE_COLS + q) * b_col_stride];
                    for (m, &am) in ar.iter().enumerate() {
                        let s = &mut acc[q * TILE_ROWS + m];
                        *s = if FUSED { am.mul_add(bq, *s) } else { am * bq + *s };
                    }
                }
            }
            let o = &mut out[(rt * col_tiles + ct) * TILE..][..TILE];
            for (o, s) in o.iter_mut().zip(&acc) {
                *o += s;
            }
        }
    }
}

/// # Safety
/// The CPU has AVX2 and FMA; `product` and `out` hold what [`tiles`] asserts.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn tiles_avx2(product: TileProduct<'_>, out: *mut f64) {
    let TileProduct {
        a,
        a_stride,
        b,
        b_k_stride,
        b_col_stride,
        k_len,
        row_tiles,
        col_tiles,
    } = product;
    let (a, b) = (a.as_ptr(), b.as_ptr());
    use core::arch::x86_64::*;
    for rt in 0..row_tiles {
        for ct in 0..col_tiles {
            let mut acc = [_mm256_setzero_pd(); 2 * TILE_COLS];
            let mut ap = a.add(rt * TILE_ROWS);
            let mut bp = b.add(ct * TILE_COLS * b_col_stride);
            for _ in 0..k_len {
                let a0 = _mm256_loadu_pd(ap);
                let a1 = _mm256_loadu_pd(ap.add(4));
                for q in 0..TILE_COLS {
                    let bq = _mm256_broadcast_sd(&*bp.add(q * b_col_stride));
                    acc[2 * q] = _mm256_fmadd_pd(a0, bq, acc[2 * q]);
                    acc[2 * q + 1] = _mm256_fmadd_pd(a1, bq, acc[2 * q + 1]);
                }
                ap = ap.add(a_stride);
                bp = bp.add(b_k_stride);
            }
            let o = out.add((rt * col_tiles + ct) * TILE);
            for q in 0..TILE_COLS {
                for m in 0..2 {
                    let p = o.add(q * TILE_ROWS + 4 * m);
                    _mm256_storeu_pd(p, _mm256_add_pd(_mm256_loadu_pd(p), acc[2 * q + m]));
                }
            }
        }
    }
}

/// # Safety
/// The CPU has AVX-512F, AVX2 and FMA; `product` and `out` hold what [`tiles`] asserts.
///
/// A tile's rows are one 512-bit register; a register block takes several row tiles and several columns at once
/// (24 accumulators), which the tile layout allows since every sum is its own chain: the bits are those of
/// [`tiles_avx2`] and of the portable fused kernel.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn tiles_avx512(product: TileProduct<'_>, out: *mut f64) {
    let mut rt = 0;
    while rt < product.row_tiles {
        match product.row_tiles - rt {
            1 => strip_avx512::<1, 24>(&product, out, rt),
            2 => strip_avx512::<2, 12>(&product, out, rt),
            3 => strip_avx512::<3, 8>(&product, out, rt),
            _ => strip_avx512::<4, 6>(&product, out, rt),
        }
        rt += (product.row_tiles - rt).min(4);
    }
}

/// Row tiles `rt..rt + RB`, all columns: blocks of `NC` columns, then of one tile's, then of 4 and 2 (the column
/// count is a multiple of 6 and `NC` is even).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn strip_avx512<const RB: usize, const NC: usize>(
    product: &TileProduct<'_>,
    out: *mut f64,
    rt: usize,
) {
    let cols = product.col_tiles * TILE_COLS;
    let mut c0 = 0;
    while c0 + NC <= cols {
        block_avx512::<RB, NC>(product, out, rt, c0);
        c0 += NC;
    }
    while c0 + TILE_COLS <= cols {
        block_avx512::<RB, TILE_COLS>(product, out, rt, c0);
        c0 += TILE_COLS;
    }
    match cols - c0 {
        0 => {}
        4 => block_avx512::<RB, 4>(product, out, rt, c0),
        _ => block_avx512::<RB, 2>(product, out, rt, c0),
    }
}

/// The sums of rows `8·rt..8·(rt + RB)` and columns `c0..c0 + NC`, added to their places in `out`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
#[inline]
unsafe fn block_avx512<const RB: usize, const NC: usize>(
    product: &TileProduct<'_>,
    out: *mut f64,
    rt: usize,
    c0: usize,
) {
    use core::arch::x86_64::*;
    let mut acc = [[_mm512_setzero_pd(); RB]; NC];
    let mut ap = product.a.as_ptr().add(rt * TILE_ROWS);
    let mut bp = product.b.as_ptr().add(c0 * product.b_col_stride);
    for _ in 0..product.k_len {
        let mut rows = [_mm512_setzero_pd(); RB];
        for (i, r) in rows.iter_mut().enumerate() {
            *r = _mm512_loadu_pd(ap.add(i * TILE_ROWS));
        }
        for (q, acc_q) in acc.iter_mut().enumerate() {
            let bq = _mm512_set1_pd(*bp.add(q * product.b_col_stride));
            for (s, &r) in acc_q.iter_mut().zip(&rows) {
                *s = _mm512_fmadd_pd(r, bq, *s);
            }
        }
        ap = ap.add(product.a_stride);
        bp = bp.add(product.b_k_stride);
    }
    for (q, acc_q) in acc.iter().enumerate() {
        let c = c0 + q;
        for (i, &s) in acc_q.iter().enumerate() {
            let o =
                out.add(((rt + i) * product.col_tiles + c / TILE_COLS) * TILE + (c % TILE_COLS) * TILE_ROWS);
            _mm512_storeu_pd(o, _mm512_add_pd(_mm512_loadu_pd(o), s));
        }
    }
}

/// Samples a forward pass takes at a time (one 512-bit register of each value).
const FORWARD_LANES: usize = 8;

/// A set's samples for a forward pass: `columns[i·stride + n]` is input i of sample n (inputs stored column by
/// column), for the samples `start..start + t.len()`.
pub(crate) struct Columns<'a> {
    pub(crate) columns: &'a [f64],
    pub(crate) stride: usize,
    pub(crate) start: usize,
    pub(crate) t: &'a [f64],
}

/// The SSE (rad²) of the samples under the weights `params` (R inputs, H units, the [`Mlp`](crate::network::Mlp)
/// layout), and, with `hidden_out`, each sample's hidden activations (unit by unit: `hidden_out[j·len + n]`).
///
/// The arithmetic is that of [`Mlp::forward`](crate::network::Mlp::forward) sample by sample (the same operations in
/// the same order, none fused), taken across samples so that it vectorises; so the bits are the same on every
/// instruction set.
pub(crate) fn forward_sse(
    isa: Isa,
    params: &[f64],
    (inputs, hidden): (usize, usize),
    set: Columns<'_>,
    scale: f64,
    hidden_out: Option<&mut [f64]>,
) -> f64 {
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Isa::Avx512` is only chosen on CPUs with AVX-512F, AVX2 and FMA.
        Isa::Avx512 => unsafe { forward_sse_avx512(params, (inputs, hidden), set, scale, hidden_out) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Isa::Avx2Fma` is only chosen on CPUs with AVX2 and FMA.
        Isa::Avx2Fma => unsafe { forward_sse_avx2(params, (inputs, hidden), set, scale, hidden_out) },
        _ => forward_sse_body(params, (inputs, hidden), set, scale, hidden_out),
    }
}

#[cfg(target_arch = "x86_64")]
with_features!("avx512f,avx2,fma", fn forward_sse_avx512(
    params: &[f64], sizes: (usize, usize), set: Columns<'_>, scale: f64, hidden_out: Option<&mut [f64]>
) -> f64 = forward_sse_body(params, sizes, set, scale, hidden_out));

#[cfg(target_arch = "x86_64")]
with_features!("avx2,fma", fn forward_sse_avx2(
    params: &[f64], sizes: (usize, usize), set: Columns<'_>, scale: f64, hidden_out: Option<&mut [f64]>
) -> f64 = forward_sse_body(params, sizes, set, scale, hidden_out));

#[inline(always)]
fn forward_sse_body(
    params: &[f64],
    (r, h): (usize, usize),
    set: Columns<'_>,
    scale: f64,
    mut hidden_out: Option<&mut [f64]>,
) -> f64 {
    let len = set.t.len();
    let mut sse = 0.0;
    let mut k0 = 0;
    while k0 + FORWARD_LANES <= len {
        let y = forward_lanes::<FORWARD_LANES>(params, (r, h), &set, k0, hidden_out.as_deref_mut());
        for (&yn, &tn) in y.iter().zip(&set.t[k0..k0 + FORWARD_LANES]) {
            let e = scale * (tn - yn);
            sse += e * e;
        }
        k0 += FORWARD_LANES;
    }
    while k0 < len {
        let [yn] = forward_lanes::<1>(params, (r, h), &set, k0, hidden_out.as_deref_mut());
        let e = scale * (set.t[k0] - yn);
        sse += e * e;
        k0 += 1;
    }
    sse
}

/// The outputs of the `N` samples from `k0` (each in the order of [`Mlp::forward`](crate::network::Mlp::forward)),
/// the lanes held in registers from the inputs to the output; their hidden activations into `hidden_out`.
#[inline(always)]
fn forward_lanes<const N: usize>(
    params: &[f64],
    (r, h): (usize, usize),
    set: &Columns<'_>,
    k0: usize,
    hidden_out: Option<&mut [f64]>,
) -> [f64; N] {
    let len = set.t.len();
    let (w1, rest) = params.split_at(h * r);
    let (b1, rest) = rest.split_at(h);
    let (w2, rest) = rest.split_at(h);
    let mut y = [rest[0]; N];
    let mut hidden_out = hidden_out;
    for j in 0..h {
        let mut z = [b1[j]; N];
        for i in 0..r {
            let w = w1[j * r + i];
            let from = i * set.stride + set.start + k0;
            let x: &[f64; N] = set.columns[from..from + N].try_into().expect("N inputs");
            for (zn, &xn) in z.iter_mut().zip(x) {
                *zn += w * xn;
            }
        }
        for zn in z.iter_mut() {
            *zn = tanh(*zn);
        }
        if let Some(out) = hidden_out.as_deref_mut() {
            out[j * len + k0..j * len + k0 + N].copy_from_slice(&z);
        }
        for (yn, &hn) in y.iter_mut().zip(&z) {
            *yn += w2[j] * hn;
        }
    }
    y
}

#[cfg(test)]
mod tests;
