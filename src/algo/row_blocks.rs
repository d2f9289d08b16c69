//! A minibatch larger than the cache, taken through a network in blocks of rows. A loss that is a
//! mean over the minibatch's n rows is its blocks' means weighted by their shares,
//! L = Σ_b (n_b / n) L_b, so its gradient is Σ_b (n_b / n) ∂L_b: the same to rounding (each sum
//! over the rows is taken block by block, then over the blocks), and to the bit for a minibatch of
//! one block.

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::prelude::*;
use rayon::prelude::*;
use std::ops::Range;

use super::grad_clip::add_gradients;

/// A minibatch of more rows than this goes through the networks in blocks. At 4096 envs (24 576
/// rows a minibatch) an activation is 25 MB, and the hidden layers' products ran at 84 % of the
/// reference product's rate alone, at 1 536 rows at 98 % (`modskill bench training`, products
/// tables, one Zen 5 run each); the bench's blocks table times the update both ways.
pub const BLOCK_ROWS: usize = 2048;

/// `ids` in the fewest blocks of at most `block_rows` rows, all of one size but the last, each with
/// its share of the rows (exactly 1 for a single block).
pub fn row_blocks(ids: &[usize], block_rows: usize) -> impl Iterator<Item = (&[usize], f64)> {
    let blocks = ids.len().div_ceil(block_rows.max(1)).max(1);
    let rows = ids.len().div_ceil(blocks).max(1);
    ids.chunks(rows).map(move |block| {
        let share = if blocks == 1 {
            1.0
        } else {
            block.len() as f64 / ids.len() as f64
        };
        (block, share)
    })
}

/// `score` of the rows `0..rows` in consecutive blocks of at most `BLOCK_ROWS`, side by side, the
/// results in the rows' order: a forward pass without gradients over a whole rollout (98 304 rows
/// at 4096 envs) in blocks whose activations (2 MB a layer of 256) stay in the last-level cache,
/// as in the update. A row's outputs are the same, to the bit, in any block of more than 64 rows
/// (gemm's ordinary path, `blocked_alike` in `f32_gemm`): the f32 products then block their inner
/// dimension by its length alone, the bf16 ones (`bf16_gemm`) by a constant.
pub fn score_in_blocks<T: Send>(rows: usize, score: impl Fn(Range<usize>) -> T + Sync) -> Vec<T> {
    (0..rows)
        .into_par_iter()
        .step_by(BLOCK_ROWS)
        .map(|start| score(start..(start + BLOCK_ROWS).min(rows)))
        .collect()
}

/// ∂L for `module`'s parameters, L the mean loss over the rows `ids`, taken block by block:
/// `block_loss(block, share)` gives the mean loss over `block` (and notes what it reports,
/// weighted by `share`).
pub fn gradients_over_blocks<M: Module>(
    module: &M,
    ids: &[usize],
    block_rows: usize,
    mut block_loss: impl FnMut(&[usize], f64) -> Tensor<1>,
) -> GradientsParams {
    let mut total: Option<GradientsParams> = None;
    for (block, share) in row_blocks(ids, block_rows) {
        let loss = block_loss(block, share);
        let loss = if share == 1.0 { loss } else { loss.mul_scalar(share) };
        let grads = GradientsParams::from_grads(loss.backward(), module);
        match &mut total {
            None => total = Some(grads),
            Some(total) => add_gradients(module, grads, total),
        }
    }
    total.expect("a minibatch has at least one row")
}

/// Asserts that gradients computed in blocks are the whole minibatch's to f32 rounding (relative to
/// the largest, which must not be 0); returns the worst difference.
#[cfg(test)]
pub(crate) fn assert_same_to_rounding(blocks: &[f32], whole: &[f32]) -> f32 {
    assert_eq!(blocks.len(), whole.len());
    let largest = whole.iter().fold(0.0f32, |m, g| m.max(g.abs()));
    let worst = blocks.iter().zip(whole).fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
    assert!(largest > 1e-3, "the gradients are not all zero");
    assert!(
        worst <= 1e-5 * largest,
        "worst difference {worst}, largest gradient {largest}"
    );
    worst
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algo::tensors::{gather_rows, tensor2};
    use crate::models::{Mlp, MlpConfig};
    use burn::module::{ModuleVisitor, Param};
    use std::cell::Cell;

    struct Flat<'a> {
        grads: &'a GradientsParams,
        values: Vec<f32>,
    }

    impl ModuleVisitor for Flat<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let g = self.grads.get::<D>(param.id).expect("every parameter has a gradient");
            self.values.extend(g.into_data().try_into_vec::<f32>().expect("f32"));
        }
    }

    fn flat(mlp: &Mlp, grads: &GradientsParams) -> Vec<f32> {
        let mut visitor = Flat {
            grads,
            values: Vec::new(),
        };
        mlp.visit(&mut visitor);
        visitor.values
    }

    #[test]
    fn blocks_cover_every_row_once_in_order_with_shares_summing_to_one() {
        let ids: Vec<usize> = (0..10).rev().collect();
        let blocks: Vec<(&[usize], f64)> = row_blocks(&ids, 4).collect();
        let sizes: Vec<usize> = blocks.iter().map(|(b, _)| b.len()).collect();
        assert_eq!(sizes, vec![4, 4, 2], "the fewest blocks of at most 4 rows");
        assert_eq!(
            blocks.iter().flat_map(|(b, _)| b.iter().copied()).collect::<Vec<_>>(),
            ids
        );
        let shares: f64 = blocks.iter().map(|(_, s)| s).sum();
        assert!((shares - 1.0).abs() < 1e-12);
        assert_eq!(blocks[0].1, 0.4);
        let one: Vec<(&[usize], f64)> = row_blocks(&ids, 10).collect();
        assert_eq!(
            one,
            vec![(&ids[..], 1.0)],
            "a minibatch that fits is one block, its share exactly 1"
        );
    }

    #[test]
    fn scoring_in_blocks_covers_the_rows_in_order() {
        let rows = 2 * BLOCK_ROWS + 5;
        let blocks = score_in_blocks(rows, |block| block);
        assert_eq!(
            blocks,
            vec![0..BLOCK_ROWS, BLOCK_ROWS..2 * BLOCK_ROWS, 2 * BLOCK_ROWS..rows]
        );
        assert_eq!(score_in_blocks(7, |block| block), vec![0..7]);
        assert_eq!(
            score_in_blocks(2 * BLOCK_ROWS, |block| block),
            vec![0..BLOCK_ROWS, BLOCK_ROWS..2 * BLOCK_ROWS],
            "no empty block after an exact multiple"
        );
        assert!(score_in_blocks(0, |block| block).is_empty());
    }

    #[test]
    fn a_mean_loss_in_blocks_has_the_whole_minibatchs_gradient_to_rounding_and_one_block_to_the_bit() {
        let device = Device::flex().autodiff();
        device.seed(11);
        let (rows, d_in) = (1000, 5);
        let mlp = MlpConfig::new(d_in, 3).with_hidden(vec![16]).init(&device);
        let data: Vec<f32> = (0..rows * d_in).map(|i| (i as f32 * 0.37).sin()).collect();
        let ids: Vec<usize> = (0..rows).map(|i| (i * 601) % rows).collect();
        let reported = Cell::new(0.0);
        let mean_square = |block: &[usize], share: f64| {
            let x = tensor2(gather_rows(&data, d_in, block), block.len(), d_in, &device);
            let loss = mlp.forward(x).square().mean();
            reported.set(reported.get() + share * loss.clone().into_scalar::<f32>() as f64);
            loss
        };
        let blocks = flat(&mlp, &gradients_over_blocks(&mlp, &ids, 300, &mean_square));
        let in_blocks = reported.take();
        let whole = flat(&mlp, &gradients_over_blocks(&mlp, &ids, rows, &mean_square));
        let whole_loss = reported.take();
        let by_hand = {
            let x = tensor2(gather_rows(&data, d_in, &ids), rows, d_in, &device);
            flat(
                &mlp,
                &GradientsParams::from_grads(mlp.forward(x).square().mean().backward(), &mlp),
            )
        };
        assert_eq!(
            whole.iter().map(|g| g.to_bits()).collect::<Vec<_>>(),
            by_hand.iter().map(|g| g.to_bits()).collect::<Vec<_>>(),
            "one block is the whole minibatch, to the bit"
        );
        assert_same_to_rounding(&blocks, &whole);
        assert!(
            (in_blocks - whole_loss).abs() <= 1e-6 * whole_loss,
            "the blocks' losses weighted by their shares: {in_blocks}, the whole's {whole_loss}"
        );
    }
}
