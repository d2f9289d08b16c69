//! C = A B in f32 on the `gemm` crate, the kernel burn's flex backend runs its products on, with
//! the same blocking and threading, so every entry of C is the same sum in the same order. What
//! differs is C's buffer: flex allocates each product's output zero-filled and then copies it to
//! re-align it, two serial passes over every output (a `perf` profile of training at 4096 envs
//! found them half of the main thread's serial time); here gemm writes C into fresh memory.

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
static RECORDED: Mutex<Vec<(GemmShape, f64)>> = Mutex::new(Vec::new());

/// Runs `run`, and returns with its result every product it ran here, each with its seconds (the
/// bench's table of the loop's products by shape). One recording at a time: a second one waits.
pub fn record_products<T>(run: impl FnOnce() -> T) -> (T, Vec<(GemmShape, f64)>) {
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
    let start = Instant::now();
    let c = product(a, b);
    let seconds = start.elapsed().as_secs_f64();
    RECORDED
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push((shape, seconds));
    c
}

fn product(a: Operand, b: Operand) -> Vec<f32> {
    assert_eq!(
        a.cols, b.rows,
        "f32 gemm: A is {} × {} and B {} × {}",
        a.rows, a.cols, b.rows, b.cols
    );
    let (m, k, n) = (a.rows, a.cols, b.cols);
    let parallelism = if m.saturating_mul(n).saturating_mul(k) >= PARALLEL_THRESHOLD {
        gemm::Parallelism::Rayon(0)
    } else {
        gemm::Parallelism::None
    };
    let ((a_rs, a_cs), (b_rs, b_cs)) = (a.strides(), b.strides());
    let mut c = Vec::<f32>::with_capacity(m * n);
    // SAFETY: A and B are m × k and k × n views of their slices (Operand checks the lengths, the
    // strides are those of the views); C has room for m × n values, which gemm writes, without
    // reading C first (read_dst = false), before they are exposed.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            false,
            a.data.as_ptr(),
            a_cs,
            a_rs,
            b.data.as_ptr(),
            b_cs,
            b_rs,
            0.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
        c.set_len(m * n);
    }
    c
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
