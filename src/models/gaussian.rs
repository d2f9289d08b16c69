//! The diagonal Gaussian policy distribution with a state-independent log-std.

use burn::prelude::*;
use rand::Rng;
use rand_distr::StandardNormal;

/// ½ log 2π.
const HALF_LOG_2PI: f64 = 0.918_938_533_204_672_7;

/// log π(a | s) = Σ_j [−½ ((a_j − μ_j)/σ_j)² − log σ_j − ½ log 2π]: mean, actions [B, A],
/// log_std [A] → [B].
pub fn gaussian_log_prob(mean: Tensor<2>, log_std: Tensor<1>, actions: Tensor<2>) -> Tensor<1> {
    let [batch, _] = mean.dims();
    let log_std = log_std.unsqueeze_dim::<2>(0);
    let z = (actions - mean) / log_std.clone().exp();
    (z.square().mul_scalar(-0.5) - log_std)
        .sub_scalar(HALF_LOG_2PI)
        .sum_dim(1)
        .reshape([batch])
}

/// H = Σ_j (½ + ½ log 2π + log σ_j), the same for every state: [A] → [1].
pub fn gaussian_entropy(log_std: Tensor<1>) -> Tensor<1> {
    log_std.add_scalar(0.5 + HALF_LOG_2PI).sum()
}

/// a = μ + σ ⊙ ε, ε ~ N(0, I), on the CPU from the caller's random stream (so a rollout is
/// reproducible whatever the backend): `mean` is B × A row-major, `std` has A values.
pub fn sample_gaussian(mean: &[f32], std: &[f32], rng: &mut impl Rng, out: &mut [f32]) {
    for ((o, m), s) in out.iter_mut().zip(mean).zip(std.iter().cycle()) {
        let eps: f32 = rng.sample(StandardNormal);
        *o = m + s * eps;
    }
}

/// log π(a | s) of the diagonal Gaussian on the CPU, for each row of `actions` and `mean`
/// (B × A row-major), with `std` of A values, into `out` (B values).
pub fn gaussian_log_prob_cpu(mean: &[f32], std: &[f32], actions: &[f32], out: &mut [f32]) {
    let na = std.len();
    let log_std_sum: f64 = std.iter().map(|s| (*s as f64).ln()).sum();
    for (i, o) in out.iter_mut().enumerate() {
        let quad: f64 = (0..na)
            .map(|j| ((actions[i * na + j] - mean[i * na + j]) / std[j]) as f64)
            .map(|z| z * z)
            .sum();
        *o = (-0.5 * quad - log_std_sum - 0.5 * na as f64 * (2.0 * std::f64::consts::PI).ln()) as f32;
    }
}

/// KL(π_old ‖ π) of two diagonal Gaussians, averaged over the batch:
/// Σ_j [log(σ_j / σ_old,j) + (σ_old,j² + (μ_old − μ)_j²) / (2 σ_j²) − ½]. `old_std` is [1, A],
/// `log_std` [A], the means [B, A].
pub fn gaussian_kl(old_mean: Tensor<2>, old_std: Tensor<2>, mean: Tensor<2>, log_std: Tensor<1>) -> Tensor<1> {
    let std = log_std.exp().unsqueeze_dim::<2>(0);
    let ratio = (std.clone() / old_std.clone()).log();
    let quad = (old_std.square() + (old_mean - mean).square()) / std.square().mul_scalar(2.0);
    (ratio + quad).sub_scalar(0.5).sum_dim(1).mean()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn log_prob_and_entropy_match_a_hand_computation() {
        let device = Device::flex();
        let mean = Tensor::<2>::from_floats([[0.0, 1.0]], &device);
        let log_std = Tensor::<1>::from_floats([0.0, 2f32.ln()], &device);
        let action = Tensor::<2>::from_floats([[1.0, 2.0]], &device);
        // z = (1, 0.5): −½(1 + 0.25) − (0 + ln 2) − 2 · ½ ln 2π
        let expected = -0.625 - 2f64.ln() - 2.0 * HALF_LOG_2PI;
        let got = gaussian_log_prob(mean, log_std.clone(), action).into_scalar::<f32>() as f64;
        assert!((got - expected).abs() < 1e-5, "{got} vs {expected}");
        let expected = 2.0 * (0.5 + HALF_LOG_2PI) + 2f64.ln();
        let got = gaussian_entropy(log_std).into_scalar::<f32>() as f64;
        assert!((got - expected).abs() < 1e-5, "{got} vs {expected}");
    }

    #[test]
    fn cpu_log_prob_matches_the_tensor_one() {
        let device = Device::flex();
        let (mean, std, actions) = ([0.0f32, 1.0, 0.5, -1.0], [1.0f32, 2.0], [1.0f32, 2.0, 0.0, 0.0]);
        let mut cpu = [0.0; 2];
        gaussian_log_prob_cpu(&mean, &std, &actions, &mut cpu);
        let t = |v: &[f32]| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [2, 2]), &device);
        let log_std = Tensor::<1>::from_floats([0.0, 2f32.ln()], &device);
        let tensor = gaussian_log_prob(t(&mean), log_std, t(&actions))
            .into_data()
            .try_into_vec::<f32>()
            .unwrap();
        for (a, b) in cpu.iter().zip(&tensor) {
            assert!((a - b).abs() < 1e-5, "{cpu:?} vs {tensor:?}");
        }
    }

    #[test]
    fn kl_matches_a_hand_computation_and_vanishes_for_equal_gaussians() {
        let device = Device::flex();
        let old_mean = Tensor::<2>::from_floats([[0.0, 0.0]], &device);
        let old_std = Tensor::<2>::from_floats([[1.0, 1.0]], &device);
        let same = gaussian_kl(
            old_mean.clone(),
            old_std.clone(),
            old_mean.clone(),
            Tensor::zeros([2], &device),
        );
        assert!(same.into_scalar::<f32>().abs() < 1e-7);
        // μ shifted by 1 on one axis, σ doubled on the other:
        // axis 0: 0 + (1 + 1)/2 − ½ = ½; axis 1: ln 2 + 1/8 − ½.
        let mean = Tensor::<2>::from_floats([[1.0, 0.0]], &device);
        let log_std = Tensor::<1>::from_floats([0.0, 2f32.ln()], &device);
        let kl = gaussian_kl(old_mean, old_std, mean, log_std).into_scalar::<f32>() as f64;
        let expected = 0.5 + 2f64.ln() + 0.125 - 0.5;
        assert!((kl - expected).abs() < 1e-5, "{kl} vs {expected}");
    }

    #[test]
    fn samples_have_the_requested_mean_and_std() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let n = 20_000;
        let mean: Vec<f32> = (0..n).flat_map(|_| [1.0, -2.0]).collect();
        let mut out = vec![0.0; 2 * n];
        sample_gaussian(&mean, &[0.5, 2.0], &mut rng, &mut out);
        for (j, (mu, sigma)) in [(1.0, 0.5), (-2.0, 2.0)].into_iter().enumerate() {
            let xs: Vec<f64> = out.iter().skip(j).step_by(2).map(|&x| x as f64).collect();
            let m = xs.iter().sum::<f64>() / n as f64;
            let s = (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n as f64).sqrt();
            assert!(
                (m - mu).abs() < 0.05 && (s - sigma).abs() < 0.05,
                "axis {j}: mean {m}, std {s}"
            );
        }
    }
}
