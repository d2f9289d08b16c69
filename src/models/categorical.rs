//! The categorical policy distribution over n choices, from the actor's logits: what a
//! high-level policy that picks one of N_k skills samples from.

use burn::prelude::*;
use burn::tensor::activation::log_softmax;
use rand::Rng;

/// log π(a | s) = log softmax(logits)_a: logits [B, n], chosen indices [B] → [B].
pub fn categorical_log_prob(logits: Tensor<2>, actions: Tensor<1, Int>) -> Tensor<1> {
    let [batch, _] = logits.dims();
    log_softmax(logits, 1)
        .gather(1, actions.reshape([batch, 1]))
        .reshape([batch])
}

/// H = −Σ_a π(a | s) log π(a | s), averaged over the batch: logits [B, n] → [1].
pub fn categorical_entropy(logits: Tensor<2>) -> Tensor<1> {
    let log_p = log_softmax(logits, 1);
    (log_p.clone().exp() * log_p).sum_dim(1).mean().neg()
}

/// KL(π_old ‖ π) = Σ_a π_old(a) (log π_old(a) − log π(a)), averaged over the batch.
pub fn categorical_kl(old_logits: Tensor<2>, logits: Tensor<2>) -> Tensor<1> {
    let (old, new) = (log_softmax(old_logits, 1), log_softmax(logits, 1));
    (old.clone().exp() * (old - new)).sum_dim(1).mean()
}

/// The log-probabilities of one row of logits, on the CPU (a numerically stable log-softmax).
fn log_softmax_row(logits: &[f32]) -> Vec<f64> {
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max) as f64;
    let log_sum = logits.iter().map(|&l| (l as f64 - max).exp()).sum::<f64>().ln() + max;
    logits.iter().map(|&l| l as f64 - log_sum).collect()
}

/// a ~ softmax(logits) for each row of `logits` (B × n row-major), on the CPU from the caller's
/// random stream: the chosen index (as f32) into `actions` and its log-probability into `log_probs`.
pub fn sample_categorical(logits: &[f32], n: usize, rng: &mut impl Rng, actions: &mut [f32], log_probs: &mut [f32]) {
    for ((row, action), log_prob) in logits.chunks(n).zip(actions.iter_mut()).zip(log_probs.iter_mut()) {
        let log_p = log_softmax_row(row);
        let u: f64 = rng.random();
        let mut cumulative = 0.0;
        let chosen = log_p
            .iter()
            .position(|lp| {
                cumulative += lp.exp();
                u < cumulative
            })
            .unwrap_or(n - 1);
        *action = chosen as f32;
        *log_prob = log_p[chosen] as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn log_prob_entropy_and_kl_match_a_hand_computation() {
        let device = Device::flex();
        // logits (0, ln 3): p = (1/4, 3/4).
        let logits = Tensor::<2>::from_floats([[0.0, 3f32.ln()]], &device);
        let chosen = Tensor::<1, Int>::from_ints([1], &device);
        let lp = categorical_log_prob(logits.clone(), chosen).into_scalar::<f32>() as f64;
        assert!((lp - 0.75f64.ln()).abs() < 1e-6, "{lp}");
        let h = categorical_entropy(logits.clone()).into_scalar::<f32>() as f64;
        let expected = -(0.25 * 0.25f64.ln() + 0.75 * 0.75f64.ln());
        assert!((h - expected).abs() < 1e-6, "{h} vs {expected}");
        // Against uniform: KL((1/4, 3/4) ‖ (1/2, 1/2)) = ¼ ln ½ + ¾ ln 3/2.
        let uniform = Tensor::<2>::zeros([1, 2], &device);
        let kl = categorical_kl(logits.clone(), uniform).into_scalar::<f32>() as f64;
        assert!((kl - (0.25 * 0.5f64.ln() + 0.75 * 1.5f64.ln())).abs() < 1e-6, "{kl}");
        assert!(categorical_kl(logits.clone(), logits).into_scalar::<f32>().abs() < 1e-7);
    }

    #[test]
    fn samples_follow_the_softmax_and_carry_their_log_probability() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let n = 20_000;
        let logits: Vec<f32> = (0..n).flat_map(|_| [0.0, 1f32.ln(), 2f32.ln()]).collect(); // p = 1/4, 1/4, 1/2
        let (mut actions, mut log_probs) = (vec![0.0; n], vec![0.0; n]);
        sample_categorical(&logits, 3, &mut rng, &mut actions, &mut log_probs);
        let share = |k: f32| actions.iter().filter(|&&a| a == k).count() as f64 / n as f64;
        assert!(
            (share(0.0) - 0.25).abs() < 0.02 && (share(2.0) - 0.5).abs() < 0.02,
            "{}",
            share(2.0)
        );
        for (a, lp) in actions.iter().zip(&log_probs) {
            let expected = if *a == 2.0 { 0.5f32.ln() } else { 0.25f32.ln() };
            assert!((lp - expected).abs() < 1e-6);
        }
    }
}
