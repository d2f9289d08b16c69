//! C = A B in f32 on the `gemm` crate, the kernel burn's flex backend runs its products on, with
//! the same blocking, so every entry of C is the same sum in the same order. What differs is the
//! threading of a few shapes that gemm threads poorly (computed as two halves of C side by side,
//! which changes no sum), and C's buffer: flex allocates each product's output zero-filled and
//! then copies it to re-align it, two serial passes over every output (a `perf` profile of
//! training at 4096 envs found them half of the main thread's serial time); here gemm writes C
//! into fresh memory.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use super::bf16_gemm::Operand;

/// Products of at least this many multiply-adds run on all threads (flex's threshold).
const PARALLEL_THRESHOLD: usize = 192 * 192 * 192;

/// The sizes of one product C = A B (A is m × k, B k × n) and which operands are read transposed:
/// what decides gemm's blocking, packing and threading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct GemmShape {
    pub m: usize,
    pub k: usize,
    pub n: usize,
    pub a_transposed: bool,
    pub b_transposed: bool,
}

impl GemmShape {
    pub fn flops(&self) -> f64 {
        2.0 * (self.m * self.k * self.n) as f64
    }
}

/// "M×K · K×N", with "ᵀ" after an operand read transposed.
impl std::fmt::Display for GemmShape {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        let mark = |transposed| if transposed { " ᵀ" } else { "" };
        let (m, k, n) = (self.m, self.k, self.n);
        write!(
            f,
            "{m}×{k}{} · {k}×{n}{}",
            mark(self.a_transposed),
            mark(self.b_transposed)
        )
    }
}

static RECORDING: AtomicBool = AtomicBool::new(false);
static RECORDED: Mutex<Vec<RecordedProduct>> = Mutex::new(Vec::new());

/// One product run during a recording: its shape, when it started and how long it took.
#[derive(Debug, Clone, Copy)]
pub struct RecordedProduct {
    pub shape: GemmShape,
    pub started: Instant,
    pub seconds: f64,
}

/// Runs `run`, and returns with its result every product it ran here, each with its start and
/// seconds (the bench's tables of the loop's products by shape and by phase). One recording at a
/// time: a second one waits.
pub fn record_products<T>(run: impl FnOnce() -> T) -> (T, Vec<RecordedProduct>) {
    static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());
    let _only = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    RECORDED.lock().unwrap_or_else(|e| e.into_inner()).clear();
    RECORDING.store(true, Ordering::SeqCst);
    let out = run();
    RECORDING.store(false, Ordering::SeqCst);
    let products = std::mem::take(&mut *RECORDED.lock().unwrap_or_else(|e| e.into_inner()));
    (out, products)
}

pub fn gemm(a: Operand, b: Operand) -> Vec<f32> {
    if !RECORDING.load(Ordering::Relaxed) {
        return product(a, b);
    }
    let shape = GemmShape {
        m: a.rows,
        k: a.cols,
        n: b.cols,
        a_transposed: a.transposed,
        b_transposed: b.transposed,
    };
    let started = Instant::now();
    let c = product(a, b);
    let seconds = started.elapsed().as_secs_f64();
    RECORDED
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(RecordedProduct {
            shape,
            started,
            seconds,
        });
    c
}

/// A threaded product whose C has at most this many rows is computed as two halves of its columns
/// side by side, each on one thread: gemm threads such products poorly (the first layer's weight
/// gradient, 61 × 24 576 ᵀ · 24 576 × 256 at 4096 envs, ran at a third of the reference product's
/// rate).
const FEW_ROWS: usize = 64;

/// A threaded product whose inner dimension is at least this many times C's longer side (a weight
/// gradient summed over a minibatch: 256 × 1536 ᵀ · 1536 × 256 at 256 envs, 256 × 24 576 ᵀ ·
/// 24 576 × 256 at 4096) is computed as two halves of C side by side: gemm threads each of its
/// many blocks along k with a fork and a join, halves on their own threads run from start to end
/// without one.
const LONG_INNER: usize = 4;

/// The halves of a long-inner product are halves of C's columns when each keeps at least this many
/// (they ran faster than halves of the rows), else halves of the rows.
const WIDE_HALF: usize = 64;

/// How a product's C is computed: whole on one thread or on gemm's threads, or as two halves side
/// by side, each on one thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    OneThread,
    Threaded,
    ColumnHalves,
    RowHalves,
}

/// Halves at a multiple of 16 rows or columns: whole vectors of gemm's AVX-512 and AVX2 kernels.
fn half(len: usize) -> usize {
    (len / 2).next_multiple_of(16)
}

impl GemmShape {
    /// How `gemm` computes a product of this shape.
    pub fn split(&self) -> Split {
        split_of(self.m, self.k, self.n)
    }
}

impl Split {
    /// Whether C is computed as two halves (else whole).
    pub fn is_halves(self) -> bool {
        matches!(self, Split::ColumnHalves | Split::RowHalves)
    }
}

impl std::fmt::Display for Split {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(match self {
            Split::OneThread => "one thread",
            Split::Threaded => "gemm's threads",
            Split::ColumnHalves => "column halves",
            Split::RowHalves => "row halves",
        })
    }
}

fn split_of(m: usize, k: usize, n: usize) -> Split {
    let threaded = m.saturating_mul(n).saturating_mul(k) >= PARALLEL_THRESHOLD;
    let long_inner = k >= LONG_INNER.saturating_mul(m.max(n));
    let (column_half, row_half) = (n.saturating_sub(half(n)), m.saturating_sub(half(m)));
    if !threaded {
        Split::OneThread
    } else if (m <= FEW_ROWS || (long_inner && column_half >= WIDE_HALF)) && blocked_alike(m, column_half) {
        Split::ColumnHalves
    } else if long_inner && blocked_alike(row_half, n) {
        Split::RowHalves
    } else {
        Split::Threaded
    }
}

/// C = A B whole, threaded by gemm where `gemm` would thread it at all: what a split replaces (the
/// bench times both).
pub fn gemm_unsplit(a: Operand, b: Operand) -> Vec<f32> {
    let split = split_of(a.rows, a.cols, b.cols);
    product_as(a, b, if split.is_halves() { Split::Threaded } else { split })
}

fn product(a: Operand, b: Operand) -> Vec<f32> {
    product_as(a, b, split_of(a.rows, a.cols, b.cols))
}

fn product_as(a: Operand, b: Operand, split: Split) -> Vec<f32> {
    assert_eq!(
        a.cols, b.rows,
        "f32 gemm: A is {} × {} and B {} × {}",
        a.rows, a.cols, b.rows, b.cols
    );
    let (m, n) = (a.rows, b.cols);
    let mut c = Vec::<f32>::with_capacity(m * n);
    let out = Output(c.as_mut_ptr());
    let one_thread = gemm::Parallelism::None;
    match split {
        Split::ColumnHalves => {
            rayon::join(
                || block(out, a, b, 0..m, 0..half(n), one_thread),
                || block(out, a, b, 0..m, half(n)..n, one_thread),
            );
        }
        Split::RowHalves => {
            rayon::join(
                || block(out, a, b, 0..half(m), 0..n, one_thread),
                || block(out, a, b, half(m)..m, 0..n, one_thread),
            );
        }
        Split::Threaded => block(out, a, b, 0..m, 0..n, gemm::Parallelism::Rayon(0)),
        Split::OneThread => block(out, a, b, 0..m, 0..n, one_thread),
    }
    // SAFETY: the calls above wrote all m × n values of C (each once).
    unsafe { c.set_len(m * n) };
    c
}

/// Whether a block of C `rows` × `cols` (the smaller half of a split) takes the same path through
/// gemm as the whole product, so that its entries are the same sums: gemm computes a product with
/// one row or column as a matrix-vector product, and blocks k by its cache model only above
/// 64 × 64 (below, in blocks of 512).
fn blocked_alike(rows: usize, cols: usize) -> bool {
    rows > 1 && cols > 1 && (rows > 64 || cols > 64)
}

/// The row-major m × n output C's buffer, shared by the calls that write its disjoint blocks.
#[derive(Clone, Copy)]
struct Output(*mut f32);
// SAFETY: each thread writes only its own block of C, and C is read only after all are joined.
unsafe impl Send for Output {}
unsafe impl Sync for Output {}

/// The block `rows` × `cols` of C = A B into `c`, which has room for A's rows × B's columns. Each
/// entry of C is the same sum in the same order as in the whole product when the block takes the
/// same path through gemm (`blocked_alike`): gemm then blocks k by its cache model and k alone.
fn block(
    c: Output,
    a: Operand,
    b: Operand,
    rows: std::ops::Range<usize>,
    cols: std::ops::Range<usize>,
    parallelism: gemm::Parallelism,
) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    assert!(rows.end <= m && cols.end <= n);
    let ((a_rs, a_cs), (b_rs, b_cs)) = (a.strides(), b.strides());
    // SAFETY: A and B are m × k and k × n views of their slices (Operand checks the lengths, the
    // strides are those of the views), so row i0 of A and column j0 of B start i0 row strides and j0
    // column strides in; C has room for m × n values, of which gemm writes the block's without
    // reading C first (read_dst = false).
    unsafe {
        gemm::gemm(
            rows.len(),
            cols.len(),
            k,
            c.0.add(rows.start * n + cols.start),
            1,
            n as isize,
            false,
            a.data.as_ptr().offset(rows.start as isize * a_rs),
            a_cs,
            a_rs,
            b.data.as_ptr().offset(cols.start as isize * b_cs),
            b_cs,
            b_rs,
            0.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(a: &Operand, b: &Operand) -> Vec<f64> {
        let at = |o: &Operand, i: usize, j: usize| {
            let (rs, cs) = o.strides();
            o.data[i * rs as usize + j * cs as usize] as f64
        };
        let mut c = vec![0.0; a.rows * b.cols];
        for i in 0..a.rows {
            for j in 0..b.cols {
                c[i * b.cols + j] = (0..a.cols).map(|p| at(a, i, p) * at(b, p, j)).sum();
            }
        }
        c
    }

    #[test]
    fn products_in_halves_are_the_threaded_product_to_the_bit() {
        let values = |n: usize, seed: f32| (0..n).map(|i| (i as f32 * 0.37 + seed).sin()).collect::<Vec<f32>>();
        // Few rows (split into column halves), a long inner dimension with wide halves (column
        // halves) and with narrow ones (row halves), and two whose column or row halves gemm would
        // block otherwise (row halves instead, not split): k = 3000 and 6000 are no multiples of 512.
        let cases = [
            ((61, 3000, 250), Split::ColumnHalves),
            ((200, 3000, 256), Split::ColumnHalves),
            ((256, 1536, 256), Split::ColumnHalves),
            ((130, 3000, 100), Split::RowHalves),
            ((24, 6000, 100), Split::RowHalves),
            ((128, 6000, 12), Split::Threaded),
        ];
        for ((m, k, n), split) in cases {
            assert_eq!(split_of(m, k, n), split, "{m} × {k} · {k} × {n}");
            let (x, dy) = (values(k * m, 0.1), values(k * n, 0.7));
            let (a, b) = (Operand::transpose_of(&x, k, m), Operand::new(&dy, k, n));
            let mut whole = Vec::<f32>::with_capacity(m * n);
            block(
                Output(whole.as_mut_ptr()),
                a,
                b,
                0..m,
                0..n,
                gemm::Parallelism::Rayon(0),
            );
            // SAFETY: `block` wrote all m × n values.
            unsafe { whole.set_len(m * n) };
            let (halves, unsplit) = (gemm(a, b), gemm_unsplit(a, b));
            let same_bits = |c: &[f32]| whole.iter().zip(c).all(|(w, h)| w.to_bits() == h.to_bits());
            assert!(same_bits(&halves), "{m} × {k} · {k} × {n}");
            assert!(same_bits(&unsplit), "{m} × {k} · {k} × {n} whole on gemm's threads");
            let c = naive(&a, &b);
            assert!(halves
                .iter()
                .zip(&c)
                .all(|(h, c)| (*h as f64 - c).abs() < 1e-3 * (1.0 + c.abs())));
        }
    }

    #[test]
    fn products_of_plain_and_transposed_operands_are_the_matrix_products() {
        let values = |n: usize, seed: f32| (0..n).map(|i| (i as f32 * 0.37 + seed).sin()).collect::<Vec<f32>>();
        // Large enough to run threaded, and a small one that does not.
        for (m, k, n) in [(300, 200, 150), (7, 5, 3)] {
            let (x, w) = (values(m * k, 0.1), values(k * n, 0.7));
            let dy = values(m * n, 1.3);
            let cases = [
                (Operand::new(&x, m, k), Operand::new(&w, k, n)),
                (Operand::new(&dy, m, n), Operand::transpose_of(&w, k, n)),
                (Operand::transpose_of(&x, m, k), Operand::new(&dy, m, n)),
            ];
            for (a, b) in cases {
                let (got, want) = (gemm(a, b), naive(&a, &b));
                assert_eq!(got.len(), a.rows * b.cols);
                for (g, w) in got.iter().zip(&want) {
                    assert!(
                        (*g as f64 - w).abs() < 1e-3 * (1.0 + w.abs()),
                        "{g} vs {w} ({m}, {k}, {n})"
                    );
                }
            }
        }
    }
}
