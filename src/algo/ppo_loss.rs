//! PPO's loss on one minibatch, L = L^CLIP + c_v L^V − c_e H, and its gradients. The actor's part
//! (L^CLIP − c_e H) and the critic's (c_v L^V) share no parameter, so each is differentiated on its
//! own thread: the same gradients, to the bit, as differentiating their sum. A minibatch larger
//! than `BLOCK_ROWS` goes through each network in blocks of rows (`row_blocks`).

use burn::optim::GradientsParams;
use burn::prelude::*;

use super::config::PpoConfig;
use super::grad_clip::add_gradients;
use super::row_blocks::gradients_over_blocks;
use super::storage::Rollout;
use super::tensors::{gather_rows, tensor1, tensor2};
use crate::envs::ActionSpace;
use crate::models::{categorical_entropy, categorical_kl, categorical_log_prob, gaussian_kl, ActorCritic};

/// The clipped surrogate: −E[min(ρ A, clip(ρ, 1 − ε, 1 + ε) A)], ρ = exp(log π − log π_old).
pub fn surrogate_loss(log_prob: Tensor<1>, old_log_prob: Tensor<1>, advantage: Tensor<1>, clip: f64) -> Tensor<1> {
    let ratio = (log_prob - old_log_prob).exp();
    let unclipped = ratio.clone() * advantage.clone();
    let clipped = ratio.clamp(1.0 - clip, 1.0 + clip) * advantage;
    unclipped.min_pair(clipped).mean().neg()
}

/// The value loss E[(V − R)²], or with `clip`, E[max((V − R)², (V_old + clip(V − V_old, ±ε) − R)²)].
pub fn value_loss(value: Tensor<1>, old_value: Tensor<1>, target: Tensor<1>, clip: Option<f64>) -> Tensor<1> {
    match clip {
        Some(clip) => {
            let clipped = old_value.clone() + (value.clone() - old_value).clamp(-clip, clip);
            (value - target.clone())
                .square()
                .max_pair((clipped - target).square())
                .mean()
        }
        None => (value - target).square().mean(),
    }
}

/// The rollout's rows `ids`, as the actor's loss reads them.
pub struct ActorBatch {
    pub inputs: Tensor<2>,
    pub actions: Tensor<2>,
    /// μ (the logits) when acting, for the KL.
    pub old_mean: Tensor<2>,
    /// The rollout's action std, [1, actions].
    pub old_std: Tensor<2>,
    pub old_log_prob: Tensor<1>,
    pub advantage: Tensor<1>,
}

/// The rollout's rows `ids`, as the critic's loss reads them.
pub struct CriticBatch {
    pub inputs: Tensor<2>,
    /// V when acting, [rows × heads].
    pub old_value: Tensor<1>,
    /// The returns, [rows × heads].
    pub target: Tensor<1>,
}

fn input_rows(rollout: &Rollout, ids: &[usize], device: &Device) -> Tensor<2> {
    tensor2(
        gather_rows(&rollout.inputs, rollout.d_input, ids),
        ids.len(),
        rollout.d_input,
        device,
    )
}

impl ActorBatch {
    pub fn gather(rollout: &Rollout, ids: &[usize], old_std: &Tensor<2>, device: &Device) -> Self {
        let pick = |data: &[f32]| ids.iter().map(|&i| data[i]).collect::<Vec<f32>>();
        let rows = |data: &[f32], width| tensor2(gather_rows(data, width, ids), ids.len(), width, device);
        Self {
            inputs: input_rows(rollout, ids, device),
            actions: rows(&rollout.actions, rollout.d_action),
            old_mean: rows(&rollout.means, rollout.d_output),
            old_std: old_std.clone(),
            old_log_prob: tensor1(pick(&rollout.log_probs), device),
            advantage: tensor1(pick(&rollout.advantages), device),
        }
    }
}

impl CriticBatch {
    pub fn gather(rollout: &Rollout, ids: &[usize], device: &Device) -> Self {
        let heads = rollout.heads;
        Self {
            inputs: input_rows(rollout, ids, device),
            old_value: tensor1(gather_rows(&rollout.values, heads, ids), device),
            target: tensor1(gather_rows(&rollout.returns, heads, ids), device),
        }
    }

    fn rows(&self) -> usize {
        self.inputs.dims()[0]
    }
}

/// The actor's part of the loss, L^CLIP − c_e H, and what it reports.
pub struct ActorLoss {
    pub loss: Tensor<1>,
    pub policy_loss: Tensor<1>,
    pub entropy: Tensor<1>,
    /// KL(π_old ‖ π), the adaptive schedule's signal.
    pub kl: f64,
}

pub fn actor_loss(model: &ActorCritic, batch: ActorBatch, space: ActionSpace, c: &PpoConfig) -> ActorLoss {
    let mean = model.action_mean(batch.inputs);
    let kl = match space {
        ActionSpace::Continuous(_) => gaussian_kl(
            batch.old_mean,
            batch.old_std,
            mean.clone().detach(),
            model.log_std.val().detach(),
        ),
        ActionSpace::Discrete(_) => categorical_kl(batch.old_mean, mean.clone().detach()),
    }
    .into_scalar::<f32>() as f64;
    let (log_prob, entropy) = match space {
        ActionSpace::Continuous(_) => (model.log_prob(mean, batch.actions), model.entropy()),
        ActionSpace::Discrete(_) => {
            let chosen = batch.actions.reshape([batch.old_log_prob.dims()[0]]).int();
            (categorical_log_prob(mean.clone(), chosen), categorical_entropy(mean))
        }
    };
    let policy_loss = surrogate_loss(log_prob, batch.old_log_prob, batch.advantage, c.clip);
    ActorLoss {
        loss: policy_loss.clone() - entropy.clone().mul_scalar(c.entropy_coef),
        policy_loss,
        entropy,
        kl,
    }
}

/// The critic's part of the loss, c_v L^V, and L^V: with several heads the sum of their losses
/// (each a mean over the minibatch).
pub fn critic_loss(model: &ActorCritic, batch: CriticBatch, c: &PpoConfig) -> (Tensor<1>, Tensor<1>) {
    let heads = batch.old_value.dims()[0] / batch.rows();
    let value = model.values(batch.inputs).reshape([batch.old_value.dims()[0]]);
    let clip = c.clip_value_loss.then_some(c.clip);
    let value_loss = value_loss(value, batch.old_value, batch.target, clip);
    let value_loss = if heads > 1 {
        value_loss.mul_scalar(heads as f64)
    } else {
        value_loss
    };
    (value_loss.clone().mul_scalar(c.value_coef), value_loss)
}

/// What one minibatch's loss reports, each a mean over its rows.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LossTerms {
    pub policy_loss: f64,
    pub entropy: f64,
    pub kl: f64,
    pub value_loss: f64,
}

/// ∂L of the rollout's rows `ids` (one minibatch) for every parameter of `model`, and the loss
/// terms: the actor's part and the critic's side by side, each through its network in blocks of at
/// most `block_rows` rows.
pub fn minibatch_gradients(
    model: &ActorCritic,
    rollout: &Rollout,
    ids: &[usize],
    old_std: &Tensor<2>,
    space: ActionSpace,
    c: &PpoConfig,
    block_rows: usize,
) -> (GradientsParams, LossTerms) {
    let device = old_std.device();
    let ((mut grads, mut terms), (critic_grads, value_loss)) = rayon::join(
        || {
            let mut terms = LossTerms::default();
            let grads = gradients_over_blocks(model, ids, block_rows, |block, share| {
                let actor = actor_loss(model, ActorBatch::gather(rollout, block, old_std, &device), space, c);
                terms.policy_loss += share * actor.policy_loss.into_scalar::<f32>() as f64;
                terms.entropy += share * actor.entropy.into_scalar::<f32>() as f64;
                terms.kl += share * actor.kl;
                actor.loss
            });
            (grads, terms)
        },
        || {
            let mut value_loss = 0.0;
            let grads = gradients_over_blocks(model, ids, block_rows, |block, share| {
                let (loss, block_value_loss) = critic_loss(model, CriticBatch::gather(rollout, block, &device), c);
                value_loss += share * block_value_loss.into_scalar::<f32>() as f64;
                loss
            });
            (grads, value_loss)
        },
    );
    add_gradients(model, critic_grads, &mut grads);
    terms.value_loss = value_loss;
    (grads, terms)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algo::row_blocks::{assert_same_to_rounding, BLOCK_ROWS};
    use crate::models::ActorCriticConfig;
    use burn::module::{ModuleVisitor, Param};

    fn t(values: &[f32]) -> Tensor<1> {
        tensor1(values.to_vec(), &Device::flex())
    }

    fn scalar(x: Tensor<1>) -> f64 {
        x.into_scalar::<f32>() as f64
    }

    #[test]
    fn the_surrogate_is_clipped_on_both_sides() {
        let (eps, ln) = (0.2, |r: f32| r.ln());
        // ρ = 1.5 with A = +1: clipped to 1.2; ρ = 0.5 with A = −1: clipped to 0.8 · −1.
        let loss = surrogate_loss(t(&[ln(1.5), ln(0.5)]), t(&[0.0, 0.0]), t(&[1.0, -1.0]), eps);
        assert!((scalar(loss) - -(1.2 - 0.8) / 2.0).abs() < 1e-6);
        // Where clipping would raise the objective, min keeps the unclipped term:
        // ρ = 0.5 with A = +1 gives 0.5 (not 0.8), ρ = 1.5 with A = −1 gives −1.5 (not −1.2).
        let loss = surrogate_loss(t(&[ln(0.5), ln(1.5)]), t(&[0.0, 0.0]), t(&[1.0, -1.0]), eps);
        assert!((scalar(loss) - -(0.5 - 1.5) / 2.0).abs() < 1e-6);
        // Inside the trust region nothing is clipped: −E[ρ A].
        let loss = surrogate_loss(t(&[ln(1.1)]), t(&[0.0]), t(&[2.0]), eps);
        assert!((scalar(loss) + 2.2).abs() < 1e-6);
    }

    #[test]
    fn the_value_loss_is_clipped_around_the_old_value() {
        // V_old = 0, V = 1, R = 1: unclipped (V − R)² = 0, clipped V = 0.2 → 0.64; max = 0.64.
        let clipped = value_loss(t(&[1.0]), t(&[0.0]), t(&[1.0]), Some(0.2));
        assert!((scalar(clipped) - 0.64).abs() < 1e-6);
        // Moving V away from R is never rewarded by the clip: V = −1, R = 1 → max(4, 0.64) = 4.
        let away = value_loss(t(&[-1.0]), t(&[0.0]), t(&[1.0]), Some(0.2));
        assert!((scalar(away) - 4.0).abs() < 1e-6);
        let plain = value_loss(t(&[1.0, 3.0]), t(&[0.0, 0.0]), t(&[1.0, 1.0]), None);
        assert!((scalar(plain) - 2.0).abs() < 1e-6);
    }

    /// Every parameter's gradient, as bits, in the module's order (none for a parameter the loss
    /// does not read: a categorical policy's log-std).
    struct GradientBits<'a> {
        grads: &'a GradientsParams,
        bits: Vec<Option<Vec<u32>>>,
    }

    impl ModuleVisitor for GradientBits<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let bits = self.grads.get::<D>(param.id).map(|g| {
                let values = g.into_data().try_into_vec::<f32>().expect("f32");
                values.iter().map(|v| v.to_bits()).collect()
            });
            self.bits.push(bits);
        }
    }

    fn bits(model: &ActorCritic, grads: &GradientsParams) -> Vec<Option<Vec<u32>>> {
        let mut visitor = GradientBits {
            grads,
            bits: Vec::new(),
        };
        model.visit(&mut visitor);
        visitor.bits
    }

    fn model(d_obs: usize, skills: usize, d_action: usize, heads: usize, device: &Device) -> ActorCritic {
        ActorCriticConfig::new(d_obs, skills, d_action)
            .with_actor_hidden(vec![16, 8])
            .with_critic_hidden(vec![16, 8])
            .with_value_heads(heads)
            .init(device)
    }

    #[test]
    fn a_minibatch_in_blocks_has_the_gradients_and_losses_of_the_whole_to_rounding() {
        let device = Device::flex().autodiff();
        device.seed(7);
        let (steps, envs, d_obs, skills, d_action) = (3, 1500, 7, 4, 3);
        let model = model(d_obs, skills, d_action, 1, &device);
        let space = ActionSpace::Continuous(d_action);
        let rollout = Rollout::made_up(steps, envs, (d_obs + skills, skills), space, 1);
        let old_std = tensor1(rollout.std.clone(), &device).unsqueeze_dim::<2>(0);
        // Every row, shuffled as the minibatches are: three blocks of 1500.
        let ids: Vec<usize> = (0..steps * envs).map(|i| (i * 7919) % (steps * envs)).collect();
        assert!(ids.len() > 2 * BLOCK_ROWS);
        let c = PpoConfig::default();
        let (blocks, terms) = minibatch_gradients(&model, &rollout, &ids, &old_std, space, &c, BLOCK_ROWS);
        let (whole, whole_terms) = minibatch_gradients(&model, &rollout, &ids, &old_std, space, &c, usize::MAX);
        let floats = |grads: &GradientsParams| -> Vec<f32> {
            bits(&model, grads)
                .into_iter()
                .flatten()
                .flatten()
                .map(f32::from_bits)
                .collect()
        };
        let (blocks, whole) = (floats(&blocks), floats(&whole));
        let worst = assert_same_to_rounding(&blocks, &whole);
        assert!(
            worst > 0.0,
            "the blocks' sums are taken in another order than the whole's"
        );
        let close = |a: f64, b: f64, what: &str| {
            assert!(
                (a - b).abs() <= 1e-5 * b.abs().max(1e-3),
                "{what}: {a} in blocks, {b} whole"
            )
        };
        close(terms.policy_loss, whole_terms.policy_loss, "policy loss");
        close(terms.entropy, whole_terms.entropy, "entropy");
        close(terms.kl, whole_terms.kl, "KL");
        close(terms.value_loss, whole_terms.value_loss, "value loss");
    }

    #[test]
    fn the_gradients_differentiated_apart_are_those_of_the_whole_loss_to_the_bit() {
        let device = Device::flex().autodiff();
        let (envs, d_obs, skills, d_action) = (48, 7, 4, 3);
        let spaces = [
            (1, ActionSpace::Continuous(d_action)),
            (2, ActionSpace::Continuous(d_action)),
            (1, ActionSpace::Discrete(d_action)),
        ];
        for (heads, space) in spaces {
            device.seed(5);
            let model = model(d_obs, skills, d_action, heads, &device);
            let rollout = Rollout::made_up(1, envs, (d_obs + skills, skills), space, heads);
            let old_std = tensor1(rollout.std.clone(), &device).unsqueeze_dim::<2>(0);
            let ids: Vec<usize> = (0..envs).rev().collect();
            let c = PpoConfig::default();
            let (apart, terms) = minibatch_gradients(&model, &rollout, &ids, &old_std, space, &c, BLOCK_ROWS);
            let whole = {
                let actor = actor_loss(&model, ActorBatch::gather(&rollout, &ids, &old_std, &device), space, &c);
                let (critic, _) = critic_loss(&model, CriticBatch::gather(&rollout, &ids, &device), &c);
                GradientsParams::from_grads((actor.loss + critic).backward(), &model)
            };
            let (apart, whole) = (bits(&model, &apart), bits(&model, &whole));
            assert_eq!(apart.len(), whole.len());
            let present = apart.iter().flatten().count();
            assert!(
                present + 1 >= apart.len(),
                "every parameter but perhaps the log-std has a gradient"
            );
            assert!(
                apart.iter().flatten().flatten().any(|&b| b != 0),
                "the gradients are not all zero"
            );
            assert_eq!(apart, whole, "{heads} value heads, {space:?}");
            assert!(terms.policy_loss.is_finite() && terms.value_loss > 0.0);
        }
    }
}
