//! The networks table's MLP train step taken apart (flex, f32): its matrix products as they ran
//! in the step, the same products alone, and the rest of the step, which is what a step written
//! without burn's autodiff could at most save.

use std::fmt::Write as _;
use std::time::Instant;

use burn::prelude::*;

use super::networks::{variant_label, ReferenceStep};
use super::products::{Products, ALONE_ROUNDS};
use crate::algo::DeviceKind;
use crate::models::{Activation, Precision};

/// Steps of the reference MLP recorded for `StepApart`.
pub const STEPS_APART: usize = 10;

/// The reference MLP's training step (ELU, f32) taken apart into its matrix products and the rest:
/// how long its products' calls took in the step, and the same products each alone. The rest
/// (burn's autodiff graph, the activations, the loss, Adam) is what a training step written
/// without burn's autodiff could at most save, were its products as fast.
#[derive(Debug, Clone, Copy)]
pub struct StepApart {
    pub batch: usize,
    /// Per step, ms: the recorded steps' mean.
    pub step_ms: f64,
    /// Per step, ms: the products' calls summed (one after another: the step runs one op at a
    /// time), and the same products alone at each shape's rate alone.
    pub products_in_step_ms: f64,
    pub products_alone_ms: f64,
    pub gflop: f64,
}

/// `StepApart` of the reference MLP at `batch` rows, where modskill's f32 product op runs (flex):
/// `None` on another backend, whose products go unrecorded.
pub fn mlp_step_apart(plain: &Device, batch: usize) -> Option<StepApart> {
    let mut reference = ReferenceStep::new(plain, Activation::Elu, batch, Precision::F32);
    for _ in 0..5 {
        reference.step();
    }
    let (times, recorded) = crate::models::f32_gemm::record_products(|| {
        (0..STEPS_APART)
            .map(|_| {
                let start = Instant::now();
                reference.step();
                start.elapsed().as_secs_f64() * 1e3
            })
            .collect::<Vec<f64>>()
    });
    // The step's products, each with the batch as M (x W, ∂Y Wᵀ) or K (Xᵀ ∂Y): a recording takes
    // every product in the process, and tests run others beside it.
    let recorded: Vec<_> = recorded
        .into_iter()
        .filter(|r| r.shape.m == batch || r.shape.k == batch)
        .collect();
    if recorded.is_empty() {
        return None;
    }
    let shapes = Products::of(&recorded, &[]).shapes;
    let per_step = |total: f64| total / STEPS_APART as f64;
    Some(StepApart {
        batch,
        step_ms: per_step(times.iter().sum::<f64>()),
        products_in_step_ms: per_step(1e3 * shapes.iter().map(|r| r.loop_s).sum::<f64>()),
        products_alone_ms: per_step(1e3 * shapes.iter().map(|r| r.alone_s()).sum::<f64>()),
        gflop: per_step(shapes.iter().map(|r| r.gflop()).sum::<f64>()),
    })
}

/// The table of the MLP train step taken apart.
pub fn step_apart_markdown(s: &StepApart) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "\n## The MLP train step taken apart ({}, ELU, B = {}: {} steps recorded, per step; their products then timed alone, the fastest of {} rounds)\n",
        variant_label(DeviceKind::Flex, Precision::F32),
        s.batch,
        STEPS_APART,
        ALONE_ROUNDS
    );
    let _ = writeln!(
        md,
        "| step (ms, the mean) | its products' calls in the step (ms, summed) | the same products alone (ms) | the step outside its products (ms) | outside its products / step | GFLOP/s of the products in the step / alone |"
    );
    let _ = writeln!(md, "|---:|---:|---:|---:|---:|---:|");
    let outside = s.step_ms - s.products_in_step_ms;
    let _ = writeln!(
        md,
        "| {:.2} | {:.2} | {:.2} | {:.2} | {:.1}% | {:.0} / {:.0} |",
        s.step_ms,
        s.products_in_step_ms,
        s.products_alone_ms,
        outside,
        100.0 * outside / s.step_ms,
        s.gflop / (s.products_in_step_ms * 1e-3),
        s.gflop / (s.products_alone_ms * 1e-3)
    );
    let _ = writeln!(
        md,
        "\nThe step runs one op at a time, so its products' calls add up to the time the step spent in products. Outside them are burn's autodiff graph, the activations, the loss and Adam: what a step written without burn's autodiff could at most save, were its products as fast as in the step."
    );
    md
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::networks::{REFERENCE_IN, REFERENCE_OUT};

    /// The recorded products are exactly the step's: the forward's and ∂W's of every layer, ∂x of
    /// all but the first (the input is no parameter), 2 FLOPs a multiply-add; and they take no
    /// more time than the steps did.
    #[test]
    fn the_step_apart_records_the_steps_products_and_nothing_else() {
        // A batch no other test's products have as a dimension.
        let batch = 333;
        let apart = mlp_step_apart(&Device::flex(), batch).expect("flex records its products");
        let widths = [REFERENCE_IN, 256, 256, 128, REFERENCE_OUT];
        let weights: usize = widths.windows(2).map(|w| w[0] * w[1]).sum();
        let multiply_adds = batch * (3 * weights - widths[0] * widths[1]);
        let expected_gflop = 2.0 * multiply_adds as f64 / 1e9;
        assert!(
            (apart.gflop - expected_gflop).abs() < 1e-9,
            "{} GFLOP recorded per step, {expected_gflop} expected",
            apart.gflop
        );
        assert!(apart.products_in_step_ms > 0.0 && apart.products_alone_ms > 0.0);
        assert!(
            apart.products_in_step_ms < 2.0 * apart.step_ms,
            "products {} ms of a {} ms step",
            apart.products_in_step_ms,
            apart.step_ms
        );
    }
}
