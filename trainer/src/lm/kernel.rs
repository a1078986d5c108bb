//! The structured JᵀJ of engine [`JtjEngine::Structured`](super::JtjEngine::Structured).
//!
//! Row n of the Jacobian (times the target scale s) is [s·w2_j·d_nj·x̃_n (for each hidden unit j), s·h̃_n] with
//! d_nj = 1 − h_nj², x̃_n = [x_n, 1] and h̃_n = [h_n, 1]. So every entry of JᵀJ is s²·(w2 factors)·a sum that does
//! not depend on w2:
//!
//! - input-layer × input-layer: G1[(j,k),(a,b)] = Σ_n d_nj·d_nk·x̃_na·x̃_nb, for unit pairs j ≤ k and input pairs
//!   a ≤ b (both symmetric): 120 × 28 sums for H = 15, R = 6, where the upper triangle of that block holds 5 565;
//! - output-layer row × any column: G2[m, p] = Σ_n h̃_nm·L_np, with L_n = [d_nj·x̃_na …, h̃_n] the Jacobian row with
//!   s and w2 taken out.
//!
//! That is 120 × 30 + 16 × 126 = 5 616 multiply-adds a sample (padding included) instead of the 7 381 of the upper
//! triangle. Both are products of a "left" and a "right" matrix over the samples of a block, computed in tiles of
//! 8 × 6 sums held in registers, each a fused multiply-add chain over the block's samples in order; the tile is then added to the
//! chunk's sum. The AVX2 + FMA kernel (chosen at run time) and the portable one compute the same chains, so their
//! bits agree (the portable kernel fuses with `f64::mul_add` wherever the target has FMA; on an x86-64 CPU without
//! FMA it multiplies and adds, and the last bits may differ).

/// Rows of a tile (two 4-lane vectors).
pub(crate) const TILE_ROWS: usize = 8;
/// Columns of a tile (six broadcasts).
pub(crate) const TILE_COLS: usize = 6;
const TILE: usize = TILE_ROWS * TILE_COLS;

use crate::network::tanh;

/// The instruction set the kernels run on, detected once per engine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// x86-64 with AVX2 and FMA.
    Avx2Fma,
    /// Plain Rust, fused multiply-adds by `f64::mul_add`.
    PortableFused,
    /// Plain Rust, separate multiply and add (x86-64 without FMA).
    PortableUnfused,
}

impl Isa {
    /// The best instruction set of this CPU.
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                Isa::Avx2Fma
            } else {
                Isa::PortableUnfused
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            Isa::PortableFused
        }
    }

    /// Name, as printed by benchmarks.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Avx2Fma => "avx2+fma",
            Isa::PortableFused => "portable (fused)",
            Isa::PortableUnfused => "portable (unfused)",
        }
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
    /// Rows of G1: unit pairs j ≤ k, padded to whole tiles.
    unit_pairs_padded: usize,
    /// Columns of G1: pairs a ≤ b of x̃ (R + 1 entries), padded to whole tiles.
    input_pairs_padded: usize,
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
            unit_pairs_padded: round_up(hidden * (hidden + 1) / 2, TILE_ROWS),
            input_pairs_padded: round_up((inputs + 1) * (inputs + 2) / 2, TILE_COLS),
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
        let g1_cols = shape.input_pairs_padded / TILE_COLS;
        let g2_cols = shape.row_len / TILE_COLS;
        for q in 0..p_len {
            let fq = factor(q);
            for p in 0..=q {
                let sum = if q < shape.tail_start {
                    let (jp, ap) = shape.unit_and_input(p);
                    let (jq, aq) = shape.unit_and_input(q);
                    let units = pair(jp.min(jq), jp.max(jq), h);
                    let inputs = pair(ap.min(aq), ap.max(aq), r + 1);
                    self.g1[tiled(units, inputs, g1_cols)]
                } else {
                    self.g2[tiled(q - shape.tail_start, p, g2_cols)]
                };
                jtj[q * p_len + p] = factor(p) * fq * sum;
            }
            jte[q] = fq * self.le[q];
        }
    }
}

/// A chunk's block buffers (rows × width, row-major), allocated once per training.
#[derive(Debug, Clone)]
pub(crate) struct Block {
    rows: usize,
    /// d_j·d_k for unit pairs j ≤ k.
    unit_pairs: Vec<f64>,
    /// x̃_a·x̃_b for pairs a ≤ b.
    input_pairs: Vec<f64>,
    /// L_n.
    left: Vec<f64>,
    /// e_n (rad).
    errors: Vec<f64>,
    /// d_n.
    slopes: Vec<f64>,
    /// h_n.
    hidden_row: Vec<f64>,
}

impl Block {
    pub(crate) fn new(shape: &Shape, rows: usize) -> Block {
        Block {
            rows,
            unit_pairs: vec![0.0; rows * shape.unit_pairs_padded],
            input_pairs: vec![0.0; rows * shape.input_pairs_padded],
            left: vec![0.0; rows * shape.row_len],
            errors: vec![0.0; rows],
            slopes: vec![0.0; shape.hidden],
            hidden_row: vec![0.0; shape.hidden],
        }
    }
}

/// One chunk's training samples: inputs (len × R), normalised targets, cached hidden activations (unit by unit,
/// `hidden[j·len + n]`).
pub(crate) struct ChunkData<'a> {
    pub(crate) x: &'a [f64],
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
        // SAFETY: `Isa::Avx2Fma` is only detected on CPUs with AVX2 and FMA.
        Isa::Avx2Fma => unsafe { accumulate_chunk_avx2(shape, params, scale, data, block, sums) },
        _ => accumulate_chunk_body(isa, shape, params, scale, data, block, sums),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn accumulate_chunk_avx2(
    shape: &Shape,
    params: &[f64],
    scale: f64,
    data: ChunkData<'_>,
    block: &mut Block,
    sums: &mut Sums,
) {
    accumulate_chunk_body(Isa::Avx2Fma, shape, params, scale, data, block, sums)
}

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
    let (upp, ipp, row_len, tail_start) = (
        shape.unit_pairs_padded,
        shape.input_pairs_padded,
        shape.row_len,
        shape.tail_start,
    );
    let w2 = &params[tail_start..tail_start + h];
    let b2 = params[tail_start + h];
    let len = data.t.len();
    sums.clear();
    let mut sse = 0.0;
    let mut k0 = 0;
    while k0 < len {
        let rows = block.rows.min(len - k0);
        for b in 0..rows {
            let n = k0 + b;
            let x = &data.x[n * r..(n + 1) * r];
            let hn = &mut block.hidden_row;
            for (j, v) in hn.iter_mut().enumerate() {
                *v = data.hidden[j * len + n];
            }
            let hn = &block.hidden_row;
            let mut y = b2;
            for j in 0..h {
                y += w2[j] * hn[j];
            }
            let e = scale * (data.t[n] - y);
            sse += e * e;
            block.errors[b] = e;
            let d = &mut block.slopes;
            for j in 0..h {
                d[j] = 1.0 - hn[j] * hn[j];
            }
            let up = &mut block.unit_pairs[b * upp..(b + 1) * upp];
            let mut idx = 0;
            for j in 0..h {
                let dj = d[j];
                for (slot, &dk) in up[idx..idx + h - j].iter_mut().zip(&d[j..]) {
                    *slot = dj * dk;
                }
                idx += h - j;
            }
            let ip = &mut block.input_pairs[b * ipp..(b + 1) * ipp];
            let augmented = |a: usize| if a < r { x[a] } else { 1.0 };
            let mut idx = 0;
            for a in 0..=r {
                let xa = augmented(a);
                for c in a..=r {
                    ip[idx] = xa * augmented(c);
                    idx += 1;
                }
            }
            let left = &mut block.left[b * row_len..(b + 1) * row_len];
            for j in 0..h {
                let dj = d[j];
                for (slot, &xi) in left[j * r..(j + 1) * r].iter_mut().zip(x) {
                    *slot = dj * xi;
                }
                left[h * r + j] = dj;
            }
            left[tail_start..tail_start + h].copy_from_slice(hn);
            left[tail_start + h] = 1.0;
        }
        let g1 = TileProduct {
            a: &block.unit_pairs,
            a_stride: upp,
            b: &block.input_pairs,
            b_stride: ipp,
            k_len: rows,
            row_tiles: upp / TILE_ROWS,
            col_tiles: ipp / TILE_COLS,
        };
        tiles(isa, g1, &mut sums.g1);
        let g2 = TileProduct {
            a: &block.left[tail_start..],
            a_stride: row_len,
            b: &block.left,
            b_stride: row_len,
            k_len: rows,
            row_tiles: shape.tail / TILE_ROWS,
            col_tiles: row_len / TILE_COLS,
        };
        tiles(isa, g2, &mut sums.g2);
        for b in 0..rows {
            let e = block.errors[b];
            for (s, &l) in sums
                .le
                .iter_mut()
                .zip(&block.left[b * row_len..(b + 1) * row_len])
            {
                *s += l * e;
            }
        }
        k0 += rows;
    }
    sums.sse = sse;
}

/// One tiled product: Σ_k A[k, tile rows]ᵀ·B[k, tile cols] over `k_len` rows, A read with row stride `a_stride`,
/// B with `b_stride`, into `row_tiles × col_tiles` tiles.
#[derive(Clone, Copy)]
struct TileProduct<'a> {
    a: &'a [f64],
    a_stride: usize,
    b: &'a [f64],
    b_stride: usize,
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
    assert!(p.b.len() >= (p.k_len - 1) * p.b_stride + p.col_tiles * TILE_COLS);
    assert!(out.len() >= p.row_tiles * p.col_tiles * TILE);
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the asserts keep every read and write in bounds; `Avx2Fma` is only detected on CPUs with both.
        Isa::Avx2Fma => unsafe { tiles_avx2(product, out.as_mut_ptr()) },
        #[cfg(not(target_arch = "x86_64"))]
        Isa::Avx2Fma => tiles_portable::<true>(product, out),
        Isa::PortableFused => tiles_portable::<true>(product, out),
        Isa::PortableUnfused => tiles_portable::<false>(product, out),
    }
}

fn tiles_portable<const FUSED: bool>(product: TileProduct<'_>, out: &mut [f64]) {
    let TileProduct {
        a,
        a_stride,
        b,
        b_stride,
        k_len,
        row_tiles,
        col_tiles,
    } = product;
    for rt in 0..row_tiles {
        for ct in 0..col_tiles {
            let mut acc = [0.0f64; TILE];
            for k in 0..k_len {
                let ar = &a[k * a_stride + rt * TILE_ROWS..][..TILE_ROWS];
                let br = &b[k * b_stride + ct * TILE_COLS..][..TILE_COLS];
                for (q, &bq) in br.iter().enumerate() {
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
        b_stride,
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
            let mut bp = b.add(ct * TILE_COLS);
            for _ in 0..k_len {
                let a0 = _mm256_loadu_pd(ap);
                let a1 = _mm256_loadu_pd(ap.add(4));
                for q in 0..TILE_COLS {
                    let bq = _mm256_broadcast_sd(&*bp.add(q));
                    acc[2 * q] = _mm256_fmadd_pd(a0, bq, acc[2 * q]);
                    acc[2 * q + 1] = _mm256_fmadd_pd(a1, bq, acc[2 * q + 1]);
                }
                ap = ap.add(a_stride);
                bp = bp.add(b_stride);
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

/// Samples a forward pass takes at a time.
const FORWARD_BLOCK: usize = 64;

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
        // SAFETY: `Isa::Avx2Fma` is only detected on CPUs with AVX2 and FMA.
        Isa::Avx2Fma => unsafe { forward_sse_avx2(params, (inputs, hidden), set, scale, hidden_out) },
        _ => forward_sse_body(params, (inputs, hidden), set, scale, hidden_out),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn forward_sse_avx2(
    params: &[f64],
    sizes: (usize, usize),
    set: Columns<'_>,
    scale: f64,
    hidden_out: Option<&mut [f64]>,
) -> f64 {
    forward_sse_body(params, sizes, set, scale, hidden_out)
}

#[inline(always)]
fn forward_sse_body(
    params: &[f64],
    (r, h): (usize, usize),
    set: Columns<'_>,
    scale: f64,
    mut hidden_out: Option<&mut [f64]>,
) -> f64 {
    let len = set.t.len();
    let (w1, rest) = params.split_at(h * r);
    let (b1, rest) = rest.split_at(h);
    let (w2, rest) = rest.split_at(h);
    let b2 = rest[0];
    let mut z = [0.0f64; FORWARD_BLOCK];
    let mut y = [0.0f64; FORWARD_BLOCK];
    let mut sse = 0.0;
    let mut k0 = 0;
    while k0 < len {
        let nb = FORWARD_BLOCK.min(len - k0);
        let (z, y) = (&mut z[..nb], &mut y[..nb]);
        y.fill(b2);
        for j in 0..h {
            z.fill(b1[j]);
            for i in 0..r {
                let w = w1[j * r + i];
                let from = i * set.stride + set.start + k0;
                for (zn, &xn) in z.iter_mut().zip(&set.columns[from..from + nb]) {
                    *zn += w * xn;
                }
            }
            for zn in z.iter_mut() {
                *zn = tanh(*zn);
            }
            if let Some(out) = hidden_out.as_deref_mut() {
                out[j * len + k0..j * len + k0 + nb].copy_from_slice(z);
            }
            let w = w2[j];
            for (yn, &hn) in y.iter_mut().zip(z.iter()) {
                *yn += w * hn;
            }
        }
        for (&yn, &tn) in y.iter().zip(&set.t[k0..k0 + nb]) {
            let e = scale * (tn - yn);
            sse += e * e;
        }
        k0 += nb;
    }
    sse
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_enumerate_the_upper_triangle_row_by_row() {
        let n = 7;
        let mut expected = 0;
        for i in 0..n {
            for k in i..n {
                assert_eq!(pair(i, k, n), expected, "({i}, {k})");
                expected += 1;
            }
        }
    }

    fn pseudo(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
            })
            .collect()
    }

    #[test]
    fn tiles_sum_the_products_of_their_rows_and_columns() {
        let (k_len, a_stride, b_stride) = (37, 2 * TILE_ROWS + 3, 2 * TILE_COLS + 1);
        let a = pseudo(k_len * a_stride, 1);
        let b = pseudo(k_len * b_stride, 2);
        let mut out = vec![0.5; 2 * 2 * TILE];
        let product = TileProduct {
            a: &a,
            a_stride,
            b: &b,
            b_stride,
            k_len,
            row_tiles: 2,
            col_tiles: 2,
        };
        tiles(Isa::PortableUnfused, product, &mut out);
        for row in 0..2 * TILE_ROWS {
            for col in 0..2 * TILE_COLS {
                let direct: f64 = (0..k_len)
                    .map(|k| a[k * a_stride + row] * b[k * b_stride + col])
                    .sum();
                let got = out[tiled(row, col, 2)] - 0.5;
                assert!((got - direct).abs() < 1e-12, "({row}, {col}): {got} vs {direct}");
            }
        }
    }

    #[test]
    fn the_detected_kernel_gives_the_portable_fused_bits() {
        let (k_len, a_stride, b_stride) = (200, 3 * TILE_ROWS + 5, 4 * TILE_COLS);
        let a = pseudo(k_len * a_stride, 3);
        let b = pseudo(k_len * b_stride, 4);
        let mut fused = vec![0.25; 3 * 4 * TILE];
        let mut detected = fused.clone();
        let product = TileProduct {
            a: &a,
            a_stride,
            b: &b,
            b_stride,
            k_len,
            row_tiles: 3,
            col_tiles: 4,
        };
        tiles(Isa::PortableFused, product, &mut fused);
        let isa = match Isa::detect() {
            Isa::PortableUnfused => Isa::PortableFused,
            other => other,
        };
        tiles(isa, product, &mut detected);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&fused), bits(&detected), "{}", isa.name());
    }
}
