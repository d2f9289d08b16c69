//! The training loop's matrix products by shape: how often each shape runs in an iteration, the
//! time its calls take there, and its rate alone on the otherwise idle machine, against the rate
//! of the reference product (the ceiling's, which it assumes for every FLOP) timed in the same
//! rounds.

use std::fmt::Write as _;

use super::networks::fastest_ms;
use super::phase_products::{by_phase, PhaseProducts};
use super::LoopRow;
use crate::algo::PhaseSpan;
use crate::models::bf16_gemm::Operand;
use crate::models::f32_gemm::{self, GemmShape, RecordedProduct};

/// One shape's products in one iteration.
#[derive(Debug, Clone)]
pub struct ShapeRow {
    pub shape: GemmShape,
    pub calls: usize,
    /// The calls' wall seconds summed (calls on different threads overlap).
    pub loop_s: f64,
    /// GFLOP/s of one such product alone, the fastest of several.
    pub alone_gflops: f64,
    /// The same, computed whole on gemm's threads where `f32_gemm` splits it in halves (timed in
    /// the same rounds; the same rate where it does not split).
    pub unsplit_gflops: f64,
}

impl ShapeRow {
    pub(super) fn gflop(&self) -> f64 {
        self.calls as f64 * self.shape.flops() / 1e9
    }

    pub(super) fn alone_s(&self) -> f64 {
        self.gflop() / self.alone_gflops
    }

    fn unsplit_s(&self) -> f64 {
        self.gflop() / self.unsplit_gflops
    }
}

/// Shapes' rows summed: their calls, GFLOP, and seconds in the loop, alone, and alone unsplit.
#[derive(Debug, Clone, Copy)]
struct Totals {
    calls: usize,
    gflop: f64,
    loop_s: f64,
    alone_s: f64,
    unsplit_s: f64,
}

impl Totals {
    fn of(rows: &[ShapeRow]) -> Self {
        Self {
            calls: rows.iter().map(|r| r.calls).sum(),
            gflop: rows.iter().map(ShapeRow::gflop).sum(),
            loop_s: rows.iter().map(|r| r.loop_s).sum(),
            alone_s: rows.iter().map(ShapeRow::alone_s).sum(),
            unsplit_s: rows.iter().map(ShapeRow::unsplit_s).sum(),
        }
    }
}

/// An iteration's products by shape, the most time first, and the reference product's rate
/// alone, timed in the same rounds as theirs.
#[derive(Debug, Clone)]
pub struct Products {
    pub shapes: Vec<ShapeRow>,
    pub reference_gflops: f64,
    /// The same products by the phase they started in (`phase_products`).
    pub by_phase: Vec<PhaseProducts>,
}

/// The product whose rate the ceiling assumes: [4096, 256] × [256, 256] (`networks::matmul_gflops`).
const REFERENCE: GemmShape = GemmShape {
    m: 4096,
    k: 256,
    n: 256,
    a_transposed: false,
    b_transposed: false,
};

impl Products {
    /// The recorded products grouped by shape, each shape then timed alone, and by the phase of
    /// `spans` they started in.
    pub fn of(recorded: &[RecordedProduct], spans: &[PhaseSpan]) -> Self {
        let mut shapes: Vec<GemmShape> = recorded.iter().map(|r| r.shape).collect();
        shapes.sort();
        shapes.dedup();
        let mut alone = alone_gflops(&[&shapes[..], &[REFERENCE]].concat());
        let (reference_gflops, _) = alone.pop().expect("the reference was timed");
        let mut rows: Vec<ShapeRow> = shapes
            .into_iter()
            .zip(alone)
            .map(|(shape, (alone_gflops, unsplit_gflops))| {
                let calls = recorded.iter().filter(|r| r.shape == shape);
                ShapeRow {
                    shape,
                    calls: calls.clone().count(),
                    loop_s: calls.map(|r| r.seconds).sum(),
                    alone_gflops,
                    unsplit_gflops,
                }
            })
            .collect();
        rows.sort_by(|a, b| b.loop_s.total_cmp(&a.loop_s));
        Self {
            shapes: rows,
            reference_gflops,
            by_phase: by_phase(spans, recorded),
        }
    }
}

/// Rounds over all the shapes when they are timed alone: a slow moment of a shared machine
/// lowers one round of every shape rather than every sample of one.
pub(super) const ALONE_ROUNDS: usize = 3;

/// GFLOP/s of each shape's product alone, as `f32_gemm` computes it and whole on gemm's threads:
/// over `ALONE_ROUNDS` rounds, the fastest of enough runs to take ~10 ms a round, 3 at least (the
/// unsplit product timed again only where it is another computation).
fn alone_gflops(shapes: &[GemmShape]) -> Vec<(f64, f64)> {
    let splits = |s: &GemmShape| s.split().is_halves();
    let mut fastest_ms = vec![(f64::INFINITY, f64::INFINITY); shapes.len()];
    for _ in 0..ALONE_ROUNDS {
        for (shape, (best, unsplit)) in shapes.iter().zip(&mut fastest_ms) {
            *best = best.min(alone_ms(*shape, f32_gemm::gemm));
            if splits(shape) {
                *unsplit = unsplit.min(alone_ms(*shape, f32_gemm::gemm_unsplit));
            }
        }
    }
    let gflops = |s: &GemmShape, ms: f64| s.flops() / (ms * 1e-3) / 1e9;
    shapes
        .iter()
        .zip(fastest_ms)
        .map(|(s, (ms, unsplit_ms))| {
            let unsplit_ms = if splits(s) { unsplit_ms } else { ms };
            (gflops(s, ms), gflops(s, unsplit_ms))
        })
        .collect()
}

/// Milliseconds of `shape`'s product by `product` on operands of its layout, the fastest of
/// ~10 ms of runs.
fn alone_ms(shape: GemmShape, product: fn(Operand, Operand) -> Vec<f32>) -> f64 {
    let values = |len: usize, phase: f32| (0..len).map(|i| (i as f32 * 0.37 + phase).sin()).collect::<Vec<f32>>();
    let (a, b) = (values(shape.m * shape.k, 0.1), values(shape.k * shape.n, 0.7));
    let operand = |data, rows, cols, transposed| match transposed {
        true => Operand::transpose_of(data, cols, rows),
        false => Operand::new(data, rows, cols),
    };
    let run = || {
        std::hint::black_box(product(
            operand(&a, shape.m, shape.k, shape.a_transposed),
            operand(&b, shape.k, shape.n, shape.b_transposed),
        ));
    };
    let once_ms = fastest_ms(1, 1, run);
    let repeats = ((10.0 / once_ms.max(1e-3)) as usize).clamp(3, 1000);
    fastest_ms(0, repeats, run).min(once_ms)
}

/// Rows shown per loop row; the rest are summed in one line.
const SHOWN: usize = 16;

/// One table per loop row that recorded its products (f32 on flex).
pub fn products_markdown(loops: &[LoopRow]) -> String {
    let mut md = String::new();
    for (l, products) in loops.iter().filter_map(|l| Some((l, l.products.as_ref()?))) {
        let reference = products.reference_gflops;
        let _ = writeln!(
            md,
            "\n## The loop's products by shape ({}, {} envs: one more iteration, recorded; each shape then timed alone, the fastest of {ALONE_ROUNDS} rounds)\n",
            super::networks::variant_label(l.backend, l.precision),
            l.num_envs
        );
        let _ = writeln!(
            md,
            "| A · B (M × K · K × N; ᵀ: read transposed) | computed as | calls | GFLOP | ms in the loop (the calls summed) | GFLOP/s in the loop | GFLOP/s alone | the same whole on gemm's threads | alone / the reference product 4096×256 · 256×256 alone ({reference:.0} GFLOP/s) | share of the products' time alone |"
        );
        let _ = writeln!(md, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|");
        let rows = &products.shapes;
        let alone_total: f64 = rows.iter().map(ShapeRow::alone_s).sum();
        let line = |md: &mut String, label: &str, computed_as: &str, t: Totals| {
            let _ = writeln!(
                md,
                "| {label} | {computed_as} | {} | {:.2} | {:.1} | {:.0} | {:.0} | {:.0} | {:.0}% | {:.1}% |",
                t.calls,
                t.gflop,
                1e3 * t.loop_s,
                t.gflop / t.loop_s,
                t.gflop / t.alone_s,
                t.gflop / t.unsplit_s,
                100.0 * t.gflop / t.alone_s / reference,
                100.0 * t.alone_s / alone_total
            );
        };
        for r in rows.iter().take(SHOWN) {
            let computed_as = r.shape.split().to_string();
            line(
                &mut md,
                &r.shape.to_string(),
                &computed_as,
                Totals::of(std::slice::from_ref(r)),
            );
        }
        if rows.len() > SHOWN {
            let label = format!("the other {} shapes", rows.len() - SHOWN);
            line(&mut md, &label, "", Totals::of(&rows[SHOWN..]));
        }
        let all = Totals::of(rows);
        line(&mut md, "**all**", "", all);
        let Totals {
            gflop,
            loop_s,
            alone_s,
            unsplit_s,
            ..
        } = all;
        let counted = l.flops_per_env_step * l.samples as f64 / 1e9;
        let _ = writeln!(
            md,
            "\nThe iteration's FLOP count (the ceiling's) is {counted:.2} GFLOP; its products ran {gflop:.2}. At the reference product's rate alone they would take {:.0} ms, alone at each shape's own rate {:.0} ms ({:.0} ms with every product whole on gemm's threads), and their calls in the loop took {:.0} ms summed over the threads.",
            1e3 * gflop / reference,
            1e3 * alone_s,
            1e3 * unsplit_s,
            1e3 * loop_s
        );
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recorded_products_are_grouped_by_shape_with_their_calls_and_times() {
        let shape = |m, k, n, a_transposed| GemmShape {
            m,
            k,
            n,
            a_transposed,
            b_transposed: false,
        };
        let (small, large) = (shape(3, 4, 5, false), shape(64, 32, 16, true));
        let recorded =
            [(small, 0.001), (large, 0.5), (small, 0.002), (large, 0.25)].map(|(shape, seconds)| RecordedProduct {
                shape,
                started: std::time::Instant::now(),
                seconds,
            });
        let products = Products::of(&recorded, &[]);
        let rows = &products.shapes;
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].shape, large, "the most time first");
        assert_eq!((rows[0].calls, rows[1].calls), (2, 2));
        assert!((rows[0].loop_s - 0.75).abs() < 1e-12 && (rows[1].loop_s - 0.003).abs() < 1e-12);
        assert!((rows[0].gflop() - 2.0 * 2.0 * 64.0 * 32.0 * 16.0 / 1e9).abs() < 1e-15);
        assert!(rows.iter().all(|r| r.alone_gflops.is_finite() && r.alone_gflops > 0.0));
        assert!(rows
            .iter()
            .all(|r| r.unsplit_gflops.is_finite() && r.unsplit_gflops > 0.0));
        assert!(products.reference_gflops > 0.0);
    }

    #[test]
    fn products_run_while_recording_are_returned_and_others_are_not() {
        // Other tests run products on other threads meanwhile, and a recording takes every
        // product in the process: only this test's shape, which no other test uses, is counted.
        let ours = GemmShape {
            m: 5,
            k: 3,
            n: 11,
            a_transposed: false,
            b_transposed: true,
        };
        let (a, b) = (vec![1.0f32; 15], vec![2.0f32; 33]);
        let product = || f32_gemm::gemm(Operand::new(&a, 5, 3), Operand::transpose_of(&b, 11, 3));
        let count = |recorded: &[RecordedProduct]| recorded.iter().filter(|r| r.shape == ours).count();
        let (c, recorded) = f32_gemm::record_products(|| {
            product();
            product()
        });
        assert_eq!(c, vec![6.0; 55]);
        assert_eq!(count(&recorded), 2);
        product();
        let ((), later) = f32_gemm::record_products(|| ());
        assert_eq!(
            count(&later),
            0,
            "a product run outside a recording is not in the next one"
        );
    }
}
