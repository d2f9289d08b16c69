//! C = A B with bf16 operands and f32 accumulation, on AVX-512-BF16 (`vdpbf16ps`).
//!
//! Each `vdpbf16ps` multiplies 16 pairs of bf16 values and adds both products of a pair to one
//! f32 lane: 32 multiply-adds per instruction, twice an f32 FMA's 16. So the operands travel as
//! pairs along the shared dimension k: A as u32 words (A[i, 2p], A[i, 2p+1]), B as blocks of
//! 32 columns holding (B[2p, c], B[2p+1, c]) side by side. The micro-kernel keeps a 12 × 32 tile
//! of C in 24 registers and streams k.
//!
//! A and B are f32 matrices, either row-major or transposed (the transpose of a row-major
//! matrix), which covers a linear layer's three products: X W, ∂Y Wᵀ and Xᵀ ∂Y. Operands are
//! rounded to bf16 to nearest-even; products and sums are exact in f32 (`bf16_round` gives the
//! operands the kernel sees, for tests).

use rayon::prelude::*;
use std::mem::MaybeUninit;

/// Columns of C per register tile: two vectors of 16 f32.
const NR: usize = 32;
/// Rows of C per register tile.
const MR: usize = 12;
/// Pairs of k per pass over a B block: 128 pairs × 32 columns × 4 bytes = 16 KiB, which stays in
/// L1 while every row tile of the task reads it.
const KC: usize = 128;

/// A logical `rows × cols` view of f32 values: row-major, or the transpose of a row-major
/// `cols × rows` matrix.
#[derive(Debug, Clone, Copy)]
pub struct Operand<'a> {
    pub data: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    pub transposed: bool,
}

impl<'a> Operand<'a> {
    pub fn new(data: &'a [f32], rows: usize, cols: usize) -> Self {
        assert_eq!(
            data.len(),
            rows * cols,
            "an operand of {rows} × {cols} needs as many values"
        );
        Self {
            data,
            rows,
            cols,
            transposed: false,
        }
    }

    /// The transpose of the row-major `cols × rows` matrix `data`, seen as `rows × cols`.
    pub fn transpose_of(data: &'a [f32], stored_rows: usize, stored_cols: usize) -> Self {
        assert_eq!(data.len(), stored_rows * stored_cols);
        Self {
            data,
            rows: stored_cols,
            cols: stored_rows,
            transposed: true,
        }
    }
}

impl Operand<'_> {
    /// (row stride, column stride) of the logical `rows × cols` view, in elements.
    pub fn strides(&self) -> (isize, isize) {
        if self.transposed {
            (1, self.rows as isize)
        } else {
            (self.cols as isize, 1)
        }
    }
}

/// Whether this CPU runs the kernel (and the OS saves the AVX-512 state).
pub fn available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512bf16")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// For tests: whether the kernel runs here, saying so when it does not (a skipped test);
/// `MODSKILL_REQUIRE_BF16=1` makes a CPU without AVX-512-BF16 fail instead.
pub fn available_or_skip() -> bool {
    let here = available();
    assert!(
        here || std::env::var_os("MODSKILL_REQUIRE_BF16").is_none(),
        "MODSKILL_REQUIRE_BF16 is set but this CPU has no AVX-512-BF16"
    );
    if !here {
        eprintln!("skipped: this CPU has no AVX-512-BF16");
    }
    here
}

/// x rounded to the nearest bf16 (ties to even), as `vcvtneps2bf16` rounds the kernel's
/// operands: NaN stays NaN (quieted). (The instruction also flushes subnormals to zero, which
/// `vdpbf16ps` does with its inputs anyway.)
pub fn bf16_round(x: f32) -> f32 {
    let bits = x.to_bits();
    if x.is_nan() {
        return f32::from_bits((bits | 0x0040_0000) & 0xffff_0000);
    }
    let rounded = bits.wrapping_add(0x7fff + ((bits >> 16) & 1)) & 0xffff_0000;
    f32::from_bits(rounded)
}

/// C = A B (A: m × k, B: k × n), row-major m × n. Panics if `available()` is false or the
/// shapes do not chain.
pub fn gemm(a: Operand, b: Operand) -> Vec<f32> {
    assert!(available(), "bf16 gemm called on a CPU without AVX-512-BF16");
    assert_eq!(
        a.cols, b.rows,
        "A is {} × {} but B is {} × {}",
        a.rows, a.cols, b.rows, b.cols
    );
    let (m, n) = (a.rows, b.cols);
    if m == 0 || n == 0 || a.cols == 0 {
        return vec![0.0; m * n];
    }
    // SAFETY (all calls below): `available()` holds.
    let a_pairs = unsafe { x86::pack_a(a) };
    let b_blocks = unsafe { x86::pack_b(b) };
    let kp = a.cols.div_ceil(2);
    let rows_per_task = rows_per_task(m);
    // C is written, not added to, by the first pass over k: no need to zero it first.
    let mut c = uninit(m * n);
    c.par_chunks_mut(rows_per_task * n)
        .enumerate()
        .for_each(|(task, c_rows)| unsafe {
            x86::multiply_rows(&a_pairs, task * rows_per_task, kp, &b_blocks, c_rows, n)
        });
    // SAFETY: every element of C was stored.
    unsafe { assume_init(c) }
}

/// `len` values to be written before they are read.
fn uninit<T>(len: usize) -> Vec<MaybeUninit<T>> {
    let mut v = Vec::with_capacity(len);
    // SAFETY: MaybeUninit values need no initialization.
    unsafe { v.set_len(len) };
    v
}

/// SAFETY: every element of `v` must have been written.
unsafe fn assume_init<T>(v: Vec<MaybeUninit<T>>) -> Vec<T> {
    let mut v = std::mem::ManuallyDrop::new(v);
    Vec::from_raw_parts(v.as_mut_ptr() as *mut T, v.len(), v.capacity())
}

/// Rows of C per parallel task, whole register tiles: one task per thread, as every task reads
/// all of B, and four per thread for tall products, where the reads are few beside the work and
/// more tasks even out the threads' loads.
fn rows_per_task(m: usize) -> usize {
    let tasks_per_thread = if m >= 2048 { 4 } else { 1 };
    let tasks = rayon::current_num_threads() * tasks_per_thread;
    m.div_ceil(tasks).div_ceil(MR) * MR
}

/// A packed for the kernel: pair p of row i at `words[i * row_stride + p * pair_stride]`.
struct PackedA {
    words: Vec<u32>,
    row_stride: usize,
    pair_stride: usize,
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;
    use std::arch::x86_64::*;

    /// Lanes `0..len` (len ≤ 16) of a vector.
    #[inline(always)]
    fn lanes(len: usize) -> u16 {
        if len >= 16 {
            0xffff
        } else {
            ((1u32 << len) - 1) as u16
        }
    }

    /// out[j] = (bf16(first[j]), bf16(second[j])) for j < out.len() ≤ 16, `second` zero if absent.
    #[inline]
    #[target_feature(enable = "avx512f,avx512bf16")]
    unsafe fn pair_up(first: *const f32, second: Option<*const f32>, out: &mut [u32]) {
        let mask = lanes(out.len());
        let lo = _mm512_cvtneps_pbh(_mm512_maskz_loadu_ps(mask, first));
        let hi = match second {
            Some(s) => _mm512_cvtneps_pbh(_mm512_maskz_loadu_ps(mask, s)),
            None => _mm512_cvtneps_pbh(_mm512_setzero_ps()),
        };
        let lo = _mm512_cvtepu16_epi32(std::mem::transmute::<__m256bh, __m256i>(lo));
        let hi = _mm512_cvtepu16_epi32(std::mem::transmute::<__m256bh, __m256i>(hi));
        let words = _mm512_or_si512(lo, _mm512_slli_epi32::<16>(hi));
        _mm512_mask_storeu_epi32(out.as_mut_ptr() as *mut i32, mask, words);
    }

    /// The pairs of the row-major rows `first` and `second` (of equal length) side by side.
    #[target_feature(enable = "avx512f,avx512bf16")]
    unsafe fn pair_rows(first: &[f32], second: Option<&[f32]>, out: &mut [u32]) {
        for (j, chunk) in out.chunks_mut(16).enumerate() {
            let at = j * 16;
            pair_up(first.as_ptr().add(at), second.map(|s| s.as_ptr().add(at)), chunk);
        }
    }

    /// The consecutive pairs of one row: (row[2p], row[2p + 1]), the last one zero-padded.
    #[target_feature(enable = "avx512f,avx512bf16")]
    unsafe fn pair_within(row: &[f32], out: &mut [u32]) {
        let full = row.len() / 32;
        for v in 0..full {
            let x = row.as_ptr().add(32 * v);
            let packed = _mm512_cvtne2ps_pbh(_mm512_loadu_ps(x.add(16)), _mm512_loadu_ps(x));
            _mm512_storeu_si512(
                out.as_mut_ptr().add(16 * v) as *mut _,
                std::mem::transmute::<__m512bh, __m512i>(packed),
            );
        }
        for p in 16 * full..out.len() {
            let lo = bf16_round(row[2 * p]).to_bits() >> 16;
            let hi = row.get(2 * p + 1).map_or(0, |&x| bf16_round(x).to_bits() >> 16);
            out[p] = lo | (hi << 16);
        }
    }

    pub(super) unsafe fn pack_a(a: Operand) -> PackedA {
        let (m, k) = (a.rows, a.cols);
        let kp = k.div_ceil(2);
        let mut words = vec![0u32; m * kp];
        if !a.transposed {
            // Row i of A is a stored row: its pairs are consecutive values.
            words
                .par_chunks_mut(kp.max(1))
                .zip(a.data.par_chunks(k.max(1)))
                .for_each(|(out, row)| pair_within(row, out));
            PackedA {
                words,
                row_stride: kp,
                pair_stride: 1,
            }
        } else {
            // Pair p of every row pairs stored rows 2p and 2p + 1: kept pair-major.
            words.par_chunks_mut(m).enumerate().for_each(|(p, out)| {
                let stored = |r: usize| &a.data[r * m..(r + 1) * m];
                pair_rows(stored(2 * p), (2 * p + 1 < k).then(|| stored(2 * p + 1)), out)
            });
            PackedA {
                words,
                row_stride: 1,
                pair_stride: m,
            }
        }
    }

    /// B in blocks of NR columns: block j holds kp × NR words, pair p of column c at p·NR + c.
    pub(super) unsafe fn pack_b(b: Operand) -> Vec<u32> {
        let (k, n) = (b.rows, b.cols);
        let kp = k.div_ceil(2);
        let mut blocks = vec![0u32; n.div_ceil(NR) * kp * NR];
        if !b.transposed {
            blocks.par_chunks_mut(kp * NR).enumerate().for_each(|(j, block)| {
                let (c0, width) = (j * NR, (n - j * NR).min(NR));
                for (p, out) in block.chunks_mut(NR).enumerate() {
                    let row = |r: usize| &b.data[r * n + c0..r * n + c0 + width];
                    pair_rows(row(2 * p), (2 * p + 1 < k).then(|| row(2 * p + 1)), &mut out[..width]);
                }
            });
        } else {
            // Column c of B is stored row c: its pairs are consecutive values.
            let mut columns = vec![0u32; n * kp];
            columns
                .par_chunks_mut(kp.max(1))
                .zip(b.data.par_chunks(k.max(1)))
                .for_each(|(out, row)| pair_within(row, out));
            blocks.par_chunks_mut(kp * NR).enumerate().for_each(|(j, block)| {
                for c in 0..(n - j * NR).min(NR) {
                    let column = &columns[(j * NR + c) * kp..(j * NR + c + 1) * kp];
                    for (p, &w) in column.iter().enumerate() {
                        block[p * NR + c] = w;
                    }
                }
            });
        }
        blocks
    }

    /// Rows `first..first + c_rows.len() / n` of C.
    #[target_feature(enable = "avx512f,avx512bf16")]
    pub(super) unsafe fn multiply_rows(
        a: &PackedA,
        first: usize,
        kp: usize,
        b: &[u32],
        c_rows: &mut [MaybeUninit<f32>],
        n: usize,
    ) {
        let rows = c_rows.len() / n;
        for j in 0..n.div_ceil(NR) {
            for p0 in (0..kp).step_by(KC) {
                let mut r = 0;
                while r < rows {
                    let tile = Tile {
                        a: a.words.as_ptr().add((first + r) * a.row_stride + p0 * a.pair_stride),
                        row_stride: a.row_stride,
                        pair_stride: a.pair_stride,
                        pairs: (kp - p0).min(KC),
                        b: b.as_ptr().add((j * kp + p0) * NR),
                        c: (c_rows.as_mut_ptr() as *mut f32).add(r * n + j * NR),
                        c_stride: n,
                        width: (n - j * NR).min(NR),
                        accumulate: p0 > 0,
                    };
                    r += match rows - r {
                        MR.. => tile_kernel::<MR>(tile),
                        8.. => tile_kernel::<8>(tile),
                        4.. => tile_kernel::<4>(tile),
                        _ => tile_kernel::<1>(tile),
                    };
                }
            }
        }
    }

    /// Where one tile's operands and result lie.
    #[derive(Clone, Copy)]
    struct Tile {
        a: *const u32,
        row_stride: usize,
        pair_stride: usize,
        pairs: usize,
        /// The B block of the tile's columns.
        b: *const u32,
        c: *mut f32,
        c_stride: usize,
        /// Columns of C stored (≤ NR).
        width: usize,
        /// Add to C (a later range of k) rather than overwrite it.
        accumulate: bool,
    }

    /// One R × NR tile of C: Σ_p A[r, pair p] · B[pair p, c]. Returns R.
    #[inline]
    #[target_feature(enable = "avx512f,avx512bf16")]
    unsafe fn tile_kernel<const R: usize>(t: Tile) -> usize {
        let (left, right) = (lanes(t.width), lanes(t.width.saturating_sub(16)));
        let mut acc = [[_mm512_setzero_ps(); 2]; R];
        if t.accumulate {
            for (r, acc) in acc.iter_mut().enumerate() {
                let row = t.c.add(r * t.c_stride);
                *acc = [
                    _mm512_maskz_loadu_ps(left, row),
                    _mm512_maskz_loadu_ps(right, row.wrapping_add(16)),
                ];
            }
        }
        for p in 0..t.pairs {
            let b0: __m512bh = std::mem::transmute(_mm512_loadu_si512(t.b.add(p * NR) as *const _));
            let b1: __m512bh = std::mem::transmute(_mm512_loadu_si512(t.b.add(p * NR + 16) as *const _));
            let a_p = t.a.add(p * t.pair_stride);
            for (r, acc) in acc.iter_mut().enumerate() {
                let pair: __m512bh = std::mem::transmute(_mm512_set1_epi32(*a_p.add(r * t.row_stride) as i32));
                acc[0] = _mm512_dpbf16_ps(acc[0], pair, b0);
                acc[1] = _mm512_dpbf16_ps(acc[1], pair, b1);
            }
        }
        for (r, acc) in acc.iter().enumerate() {
            let row = t.c.add(r * t.c_stride);
            _mm512_mask_storeu_ps(row, left, acc[0]);
            _mm512_mask_storeu_ps(row.wrapping_add(16), right, acc[1]);
        }
        R
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod x86 {
    use super::*;
    pub(super) unsafe fn pack_a(_: Operand) -> PackedA {
        unreachable!("available() is false off x86-64")
    }
    pub(super) unsafe fn pack_b(_: Operand) -> Vec<u32> {
        unreachable!("available() is false off x86-64")
    }
    pub(super) unsafe fn multiply_rows(
        _: &PackedA,
        _: usize,
        _: usize,
        _: &[u32],
        _: &mut [MaybeUninit<f32>],
        _: usize,
    ) {
        unreachable!("available() is false off x86-64")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random(len: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
        (0..len).map(|_| rng.random_range(-1.0f32..1.0)).collect()
    }

    /// C = A B in f64 from the bf16-rounded operands (what the kernel computes, up to the
    /// rounding of its f32 sums), with Σ_p |A[i, p] B[p, j]| for each element.
    fn reference(a: Operand, b: Operand) -> Vec<(f64, f64)> {
        let at = |x: Operand, i: usize, j: usize| {
            let v = if x.transposed {
                x.data[j * x.rows + i]
            } else {
                x.data[i * x.cols + j]
            };
            bf16_round(v) as f64
        };
        let mut c = vec![(0.0, 0.0); a.rows * b.cols];
        for i in 0..a.rows {
            for j in 0..b.cols {
                let terms = (0..a.cols).map(|p| at(a, i, p) * at(b, p, j));
                c[i * b.cols + j] = terms.fold((0.0, 0.0), |(s, abs), t| (s + t, abs + t.abs()));
            }
        }
        c
    }

    #[test]
    fn bf16_rounding_is_to_nearest_even() {
        assert_eq!(bf16_round(1.0), 1.0);
        // 1 + 2⁻⁸ lies halfway between bf16 neighbours 1 and 1 + 2⁻⁷: ties go to the even one, 1.
        assert_eq!(bf16_round(1.0 + 1.0 / 256.0), 1.0);
        assert_eq!(bf16_round(1.0 + 3.0 / 256.0), 1.0 + 4.0 / 256.0);
        assert_eq!(bf16_round(-2.5), -2.5);
        // A NaN whose payload lies in the bits that rounding drops stays NaN, not infinity.
        assert!(bf16_round(f32::from_bits(0x7f80_0001)).is_nan());
        assert_eq!(bf16_round(f32::INFINITY), f32::INFINITY);
    }

    #[test]
    fn products_match_the_rounded_operands_in_every_layout_and_odd_shape() {
        if !available_or_skip() {
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        // Odd k, n off the 32-column blocks, m off the 12-row tiles, k = 1, and a wide case.
        for &(m, k, n) in &[
            (1, 1, 1),
            (13, 7, 33),
            (37, 61, 70),
            (100, 256, 12),
            (5, 300, 64),
            (130, 2, 31),
            (20, 1100, 40),
        ] {
            let (a, b) = (random(m * k, &mut rng), random(k * n, &mut rng));
            for (ta, tb) in [(false, false), (true, false), (false, true), (true, true)] {
                // The same logical A and B, stored as given or transposed.
                let stored = |x: &[f32], rows: usize, cols: usize, t: bool| -> Vec<f32> {
                    if !t {
                        return x.to_vec();
                    }
                    (0..cols * rows).map(|s| x[(s % rows) * cols + s / rows]).collect()
                };
                let (sa, sb) = (stored(&a, m, k, ta), stored(&b, k, n, tb));
                let op = |data, rows, cols, t| {
                    if t {
                        Operand::transpose_of(data, cols, rows)
                    } else {
                        Operand::new(data, rows, cols)
                    }
                };
                let (oa, ob) = (op(&sa, m, k, ta), op(&sb, k, n, tb));
                let got = gemm(oa, ob);
                let want = reference(oa, ob);
                for (g, (w, abs)) in got.iter().zip(&want) {
                    // The products of bf16 values are exact in f32; what remains is the rounding
                    // of k f32 additions, ~√k · 2⁻²⁴ · Σ|terms| (4× that as the bound). bf16
                    // rounding of the operands, were it missing or doubled, would be ~2⁻⁹ · Σ|terms| / √k.
                    let bound = 1e-7 + 4.0 * (k as f64).sqrt() * 2f64.powi(-24) * abs;
                    assert!(
                        (*g as f64 - w).abs() <= bound,
                        "{m}×{k}×{n} (A transposed {ta}, B transposed {tb}): got {g}, want {w} (bound {bound})"
                    );
                }
            }
        }
    }

    #[test]
    fn products_are_within_bf16_precision_of_f32() {
        if !available_or_skip() {
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (m, k, n) = (64, 256, 96);
        let (a, b) = (random(m * k, &mut rng), random(k * n, &mut rng));
        let got = gemm(Operand::new(&a, m, k), Operand::new(&b, k, n));
        let mut worst: f64 = 0.0;
        for i in 0..m {
            for j in 0..n {
                let exact: f64 = (0..k).map(|p| a[i * k + p] as f64 * b[p * n + j] as f64).sum();
                let scale: f64 = (0..k).map(|p| (a[i * k + p] as f64 * b[p * n + j] as f64).abs()).sum();
                worst = worst.max((got[i * n + j] as f64 - exact).abs() / scale);
            }
        }
        // Each operand carries a relative error ≤ 2⁻⁹ of random sign, so the sum's has a standard
        // deviation of about 1.1 · 2⁻⁹ · Σ|a b| / √k for these uniform operands; the bound is
        // 8 · 2⁻⁹ / √k, beyond the largest of 6 144 such errors (about 5 · 2⁻⁹ / √k).
        let bound = 8.0 * 2f64.powi(-9) / (k as f64).sqrt();
        assert!(worst < bound, "worst error {worst} of Σ|a b| (bound {bound})");
        assert!(worst > 1e-6, "bf16 rounding must show ({worst}): is this f32?");
    }
}
