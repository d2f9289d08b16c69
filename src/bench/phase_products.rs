//! The loop's phases against the matrix products run in them: each phase's wall time beside what
//! its products would take at the reference product's rate alone (the shape whose rate the
//! ceiling assumes for every FLOP, timed with the products by shape). What a phase takes beyond
//! that is its work outside its products (element-wise passes, losses, autodiff, bookkeeping,
//! products slower than the reference, a waiting core): the networks' side of the loop's distance
//! to its ceiling, phase by phase.

use std::fmt::Write as _;

use super::networks::variant_label;
use super::LoopRow;
use crate::algo::{Phase, PhaseSpan};
use crate::models::f32_gemm::RecordedProduct;

/// One phase of the recorded iteration: its wall time (its spans summed, the optimizers' steps
/// inside the update's) and the GFLOP of the products that started in it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseProducts {
    pub phase: Phase,
    pub wall_s: f64,
    pub gflop: f64,
}

/// Every phase with its spans' wall time and the products that started within one of them.
pub fn by_phase(spans: &[PhaseSpan], recorded: &[RecordedProduct]) -> Vec<PhaseProducts> {
    Phase::ALL
        .iter()
        .map(|&phase| {
            let its_spans: Vec<&PhaseSpan> = spans.iter().filter(|s| s.phase == phase).collect();
            let within = |p: &&RecordedProduct| its_spans.iter().any(|s| s.start <= p.started && p.started < s.end);
            PhaseProducts {
                phase,
                wall_s: its_spans.iter().map(|s| s.seconds()).sum(),
                gflop: recorded.iter().filter(within).map(|p| p.shape.flops() / 1e9).sum(),
            }
        })
        .collect()
}

/// The phase as the table names it: the update's wall time here holds its optimizers' steps.
fn label(phase: Phase) -> &'static str {
    match phase {
        Phase::Updates => "objective training beside PPO epochs, their Adam steps included",
        other => other.name(),
    }
}

/// The table of the loop rows' phases against their products (rows without a recording are left
/// out), the phases with products only.
pub fn phase_products_markdown(loops: &[LoopRow]) -> String {
    let mut md = String::new();
    for l in loops {
        let Some(products) = &l.products else { continue };
        let reference = products.reference_gflops;
        let _ = writeln!(
            md,
            "\n## The networks' phases against their products ({}, {} envs: the recorded iteration, its products at the reference product's rate alone, {reference:.0} GFLOP/s)\n",
            variant_label(l.backend, l.precision),
            l.num_envs
        );
        let _ = writeln!(
            md,
            "| phase | wall (ms) | its products (GFLOP) | those at the reference rate (ms) | wall / that | wall beyond that (ms) | share of the phases' time beyond |"
        );
        let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|---:|");
        let rows: Vec<PhaseProducts> = products.by_phase.iter().copied().filter(|p| p.gflop > 0.0).collect();
        let beyond = |wall_s: f64, gflop: f64| wall_s - gflop / reference;
        let all_beyond: f64 = rows.iter().map(|p| beyond(p.wall_s, p.gflop)).sum();
        let line = |md: &mut String, label: &str, wall_s: f64, gflop: f64| {
            let _ = writeln!(
                md,
                "| {label} | {:.0} | {gflop:.2} | {:.0} | {:.2} | {:.0} | {:.0}% |",
                1e3 * wall_s,
                1e3 * gflop / reference,
                wall_s * reference / gflop,
                1e3 * beyond(wall_s, gflop),
                100.0 * beyond(wall_s, gflop) / all_beyond
            );
        };
        for p in &rows {
            line(&mut md, label(p.phase), p.wall_s, p.gflop);
        }
        let sum = |f: fn(&PhaseProducts) -> f64| rows.iter().map(f).sum::<f64>();
        line(&mut md, "**these phases**", sum(|p| p.wall_s), sum(|p| p.gflop));
    }
    if !md.is_empty() {
        md.push_str("\nA product counts in the phase it started in. Beyond its products at the reference rate a phase spends its element-wise passes, losses, autodiff and bookkeeping, its products' shortfall from the reference rate, and any core it leaves waiting: the networks' side of what separates the recorded iteration from its ceiling.\n");
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::f32_gemm::GemmShape;
    use std::time::{Duration, Instant};

    /// Products count in the span they started in, a phase's spans add up, a product started
    /// outside every span counts nowhere.
    #[test]
    fn products_count_in_the_phase_they_started_in() {
        let t0 = Instant::now();
        let at = |ms: u64| t0 + Duration::from_millis(ms);
        let span = |phase, from, to| PhaseSpan {
            phase,
            start: at(from),
            end: at(to),
        };
        // Acting, physics, acting again, then the update.
        let spans = [
            span(Phase::Acting, 0, 10),
            span(Phase::Physics, 10, 30),
            span(Phase::Acting, 30, 35),
            span(Phase::Updates, 35, 100),
        ];
        let shape = GemmShape {
            m: 1000,
            k: 500,
            n: 2,
            a_transposed: false,
            b_transposed: false,
        };
        let product = |ms| RecordedProduct {
            shape,
            started: at(ms),
            seconds: 0.001,
        };
        // Two in acting (one in each span), one at the update's first instant, one after the end.
        let recorded = [product(5), product(30), product(35), product(100)];
        let phases = by_phase(&spans, &recorded);
        assert_eq!(phases.len(), Phase::ALL.len());
        let of = |phase| *phases.iter().find(|p| p.phase == phase).unwrap();
        let gflop = shape.flops() / 1e9;
        assert_eq!(of(Phase::Acting).gflop, 2.0 * gflop);
        assert_eq!(of(Phase::Updates).gflop, gflop);
        assert_eq!(of(Phase::Physics).gflop, 0.0);
        assert_eq!(
            of(Phase::Rewards),
            PhaseProducts {
                phase: Phase::Rewards,
                wall_s: 0.0,
                gflop: 0.0
            }
        );
        assert!((of(Phase::Acting).wall_s - 0.015).abs() < 1e-9);
        assert!((of(Phase::Updates).wall_s - 0.065).abs() < 1e-9);
    }
}
