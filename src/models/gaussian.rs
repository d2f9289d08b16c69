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
