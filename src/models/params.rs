//! Parameter counts of the policy architectures and discriminator sets (paper Section V-B:
//! MoE and OMoE are kept comparable in size to the MLP).

use burn::prelude::*;
use std::fmt::Write as _;

use super::actor_critic::{ActorCriticConfig, PolicyArch};
use super::discriminator::DiscriminatorSetConfig;
use super::discriminator_spec::{DiscriminatorSpec, PRESETS};
use crate::envs::ObsLayout;

/// One architecture's parameter counts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PolicyParams {
    pub arch: PolicyArch,
    /// Actor trunk and log-std.
    pub actor: usize,
    pub critic: usize,
}

/// Counts for every policy architecture built from `base` (only `arch` changes).
pub fn policy_params(base: &ActorCriticConfig) -> Vec<PolicyParams> {
    let device = Device::flex();
    PolicyArch::all()
        .into_iter()
        .map(|arch| {
            let model = base.clone().with_arch(arch).init(&device);
            PolicyParams {
                arch,
                actor: model.actor_params(),
                critic: model.critic.num_params(),
            }
        })
        .collect()
}

/// Markdown tables of the policy and discriminator parameter counts.
pub fn params_markdown(base: &ActorCriticConfig, layout: &ObsLayout, disc_hidden: &[usize]) -> String {
    let rows = policy_params(base);
    let mlp = rows[0].actor as f64;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "Policy input [o^p, one_hot(k)] = {} + {} = {}; {} actions; MLP actor {:?}; {} experts × {:?} → {}\n",
        base.d_obs,
        base.n_skills,
        base.d_input(),
        base.d_action,
        base.actor_hidden,
        base.n_experts,
        base.expert_hidden,
        base.d_feature
    );
    let _ = writeln!(
        md,
        "| policy | actor parameters | actor / MLP actor | critic parameters |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|");
    for r in &rows {
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} | {} |",
            r.arch.name(),
            r.actor,
            r.actor as f64 / mlp,
            r.critic
        );
    }
    let _ = writeln!(md, "\n| discriminator set | discriminators | parameters |");
    let _ = writeln!(md, "|---|---:|---:|");
    let device = Device::flex();
    for preset in PRESETS {
        let columns = DiscriminatorSpec::preset(preset)
            .and_then(|s| s.resolve(layout))
            .expect("presets resolve on o^m");
        let set = DiscriminatorSetConfig::new(columns, base.n_skills)
            .with_hidden(disc_hidden.to_vec())
            .init(&device);
        let _ = writeln!(md, "| {preset} | {} | {} |", set.len(), set.num_params());
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moe_and_omoe_are_the_same_size_and_comparable_to_the_mlp() {
        let rows = policy_params(&ActorCriticConfig::new(45, 100, 12));
        let (mlp, moe, omoe) = (rows[0].actor, rows[1].actor, rows[2].actor);
        // MLP 145→256→256→128→12: 137 612 weights and biases + 12 log-stds.
        assert_eq!(mlp, 137_612 + 12);
        // Six experts 145→64→64→64, encoder 145→6, head 64→12: 105 984 + 876 + 780 + 12.
        assert_eq!(moe, 105_984 + 876 + 780 + 12);
        assert_eq!(moe, omoe, "Gram–Schmidt has no parameters");
        assert!(rows.iter().all(|r| r.critic == rows[0].critic));
    }
}
