//! D3's balancing of a reward of several factors (ETH, CoRL 2025; the reward normalizer of
//! Phasic Policy Gradient): each factor's reward is divided by the running std of its own
//! discounted return, a critic head learns each factor's value, and the policy learns from
//!
//! ```text
//! A = Σ_h w_h (A_h − mean A_h) / std A_h          over the heads h: the factors, then the regularization
//! ```
//!
//! so that no factor carries the others by its scale (the paper's MD: the gravity and joint
//! discriminators, which a pose satisfies, outweigh the velocity one in the mean of log q_i).

use serde::{Deserialize, Serialize};

use super::log::NamedValues;
use super::normalizer::RunningNorm;
use super::storage::Rollout;

/// The smallest return std a factor's rewards are divided by (before they have any spread).
const MIN_RETURN_STD: f64 = 1e-3;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeadBalance {
    /// The heads' names: the factors', then "regularization".
    names: Vec<String>,
    /// w_h of every head.
    weights: Vec<f64>,
    /// Of each factor head: every env's running discounted return …
    returns: Vec<Vec<f64>>,
    /// … and the running variance of those returns.
    spread: Vec<RunningNorm>,
}

impl HeadBalance {
    /// For the factors `factors` (the regularization's head comes last), `envs` envs, with the
    /// weights `weights` (factors', then the regularization's; empty: all 1).
    pub fn new(factors: &[String], weights: &[f64], envs: usize) -> Self {
        let heads = factors.len() + 1;
        let mut names = factors.to_vec();
        names.push("regularization".into());
        Self {
            names,
            weights: if weights.is_empty() {
                vec![1.0; heads]
            } else {
                weights.to_vec()
            },
            returns: vec![vec![0.0; envs]; factors.len()],
            spread: vec![RunningNorm::new(1); factors.len()],
        }
    }

    pub fn heads(&self) -> usize {
        self.names.len()
    }

    /// Divides each factor head's rewards in `rollout.head_rewards` by the running std of its
    /// discounted return (γ), updated with this rollout's; the regularization keeps its units.
    pub fn normalize_rewards(&mut self, rollout: &mut Rollout, gamma: f64) {
        let (h, n) = (self.heads(), rollout.envs);
        for (f, (returns, spread)) in self.returns.iter_mut().zip(&mut self.spread).enumerate() {
            let mut seen = Vec::with_capacity(rollout.len());
            for k in 0..rollout.len() {
                let i = k % n;
                returns[i] = gamma * returns[i] + rollout.head_rewards[k * h + f] as f64;
                seen.push(returns[i] as f32);
                if rollout.terminated[k] || rollout.truncated[k] {
                    returns[i] = 0.0;
                }
            }
            spread.update(&seen, 1);
            let scale = spread.std()[0].max(MIN_RETURN_STD);
            for k in 0..rollout.len() {
                let r = &mut rollout.head_rewards[k * h + f];
                *r = (*r as f64 / scale) as f32;
            }
        }
    }

    /// The policy's advantages from every head's (each normalized over the batch, then weighted).
    pub fn combine(&self, per_head: &[Vec<f32>]) -> Vec<f32> {
        let mut combined = vec![0.0f64; per_head[0].len()];
        for (advantages, w) in per_head.iter().zip(&self.weights) {
            let n = advantages.len() as f64;
            let mean = advantages.iter().map(|&a| a as f64).sum::<f64>() / n;
            let std = (advantages.iter().map(|&a| (a as f64 - mean).powi(2)).sum::<f64>() / n).sqrt() + 1e-8;
            for (c, &a) in combined.iter_mut().zip(advantages) {
                *c += w * (a as f64 - mean) / std;
            }
        }
        combined.into_iter().map(|a| a as f32).collect()
    }

    /// The log's columns: each factor's return std.
    pub fn stat_names(&self) -> Vec<String> {
        self.names[..self.spread.len()]
            .iter()
            .map(|name| format!("return_std_{name}"))
            .collect()
    }

    pub fn stats(&self) -> NamedValues {
        self.stat_names()
            .into_iter()
            .zip(&self.spread)
            .map(|(name, s)| (name, s.std()[0]))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_factor_is_divided_by_its_own_return_spread_and_the_regularization_is_not() {
        // One env, 4 steps, two factors of scales 1 and 100, and the regularization.
        let mut r = Rollout::new(4, 1, (1, 1), (1, 1), 1, 0).with_value_heads(3);
        for (k, x) in [1.0f32, -1.0, 1.0, -1.0].iter().enumerate() {
            r.head_rewards[k * 3..k * 3 + 3].copy_from_slice(&[*x, 100.0 * x, -0.5]);
        }
        let mut balance = HeadBalance::new(&["a".into(), "b".into()], &[], 1);
        balance.normalize_rewards(&mut r, 0.0);
        let head = |h: usize| (0..4).map(|k| r.head_rewards[k * 3 + h]).collect::<Vec<_>>();
        assert_eq!(
            head(0),
            head(1),
            "the same factor at another scale is the same after normalization"
        );
        assert!(
            (head(0)[0] - 1.0).abs() < 1e-6,
            "γ = 0: returns are the rewards, std 1: {:?}",
            head(0)
        );
        assert_eq!(head(2), vec![-0.5; 4]);
        assert_eq!(balance.stat_names(), vec!["return_std_a", "return_std_b"]);
        assert!((balance.stats()[1].1 - 100.0).abs() < 1e-6);
    }

    #[test]
    fn advantages_are_normalized_per_head_and_weighted() {
        let balance = HeadBalance::new(&["a".into()], &[2.0, 1.0], 3);
        let combined = balance.combine(&[vec![1.0, 2.0, 3.0], vec![300.0, 200.0, 100.0]]);
        // Head a: (−1.22, 0, 1.22) × 2; the regularization: (1.22, 0, −1.22) × 1.
        let z = (1.5f64).sqrt() as f32;
        for (c, want) in combined.iter().zip([-z, 0.0, z]) {
            assert!((c - want).abs() < 1e-4, "{combined:?}");
        }
    }
}
