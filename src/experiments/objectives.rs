//! The objective ablation's variants: the paper's SD1 and MD, and the objectives beyond them,
//! each a config derived from the base (`Ablation::Objective`).

use crate::algo::{ObjectiveKind, SkillPrior};
use crate::config::Config;
use crate::eval::EvalError;
use crate::models::DiscriminatorSpec;

/// The objective ablation's variants.
pub const OBJECTIVE_VARIANTS: [&str; 5] = ["sd1", "md", "md-balanced", "metra", "factorized"];

/// The fall penalty of the balanced variants, in the regularization head's units: the
/// regularization costs about 0.01 a step (Table I × dt, the quick runs' logs), so a fall spares
/// about 1 of discounted return (γ = 0.99: ~100 steps) and would pay without it; −2 outweighs that
/// twice. (`[skills] clip_total_at_zero`, which guards the paper's runs against this, clips a sum
/// that balancing keeps apart.)
const BALANCED_FALL_PENALTY: f64 = -2.0;

/// `config` with the objective variant `variant` (one of `OBJECTIVE_VARIANTS`).
pub fn objective_variant(config: &mut Config, base: &Config, variant: &str) -> Result<(), EvalError> {
    let balanced = |config: &mut Config| {
        config.skills.balance = true;
        config.skills.clip_total_at_zero = false;
        config.skills.termination_penalty = BALANCED_FALL_PENALTY;
    };
    let preset = |name: &str| base.discriminator.with_preset(name);
    match variant {
        "sd1" | "md" => config.discriminator = preset(variant)?,
        "md-balanced" => {
            config.discriminator = preset("md")?;
            balanced(config);
        }
        "metra" => {
            config.skills.objective = ObjectiveKind::Metra;
            config.skills.prior = SkillPrior::UnitSphere;
            config.skills.dims = 2;
            // Balanced too: r^S = Δφᵀz starts near 0 and grows with φ, so under the paper's mix
            // (clipped at 0 against Table I's penalties) the quick run's every step paid 0.
            balanced(config);
        }
        "factorized" => {
            config.skills.objective = ObjectiveKind::Factorized;
            config.discriminator = DiscriminatorSpec {
                preset: "custom".into(),
                groups: vec![vec!["gravity".into()], vec!["joint_pos".into(), "joint_vel".into()]],
                disjoint: true,
                ..base.discriminator.clone()
            };
            balanced(config);
        }
        _ => {}
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::ablation::{training_differences, Ablation};

    #[test]
    fn the_objective_ablation_shares_the_papers_variants_and_configures_its_own() {
        let base = Config::default();
        let objective = Ablation::Objective;
        for paper in ["sd1", "md"] {
            let mine = objective.configure(&base, paper, 1).unwrap();
            let theirs = Ablation::Discriminator.configure(&base, paper, 1).unwrap();
            assert!(
                training_differences(&theirs, &mine).is_empty(),
                "{paper} is the discriminator ablation's cell"
            );
        }
        assert_eq!(objective.other(), Ablation::Discriminator);
        let balanced = objective.configure(&base, "md-balanced", 0).unwrap();
        assert!(balanced.skills.balance && !balanced.skills.clip_total_at_zero);
        assert!(balanced.skills.termination_penalty < 0.0 && balanced.validate().is_ok());
        let metra = objective.configure(&base, "metra", 0).unwrap();
        assert_eq!(
            (metra.skills.objective, metra.skills.prior, metra.skills.dims),
            (ObjectiveKind::Metra, SkillPrior::UnitSphere, 2)
        );
        let factorized = objective.configure(&base, "factorized", 0).unwrap();
        assert_eq!(factorized.skills.objective, ObjectiveKind::Factorized);
        let groups = factorized.discriminator.resolved_groups().unwrap();
        assert_eq!(
            groups,
            vec![
                vec!["gravity".to_string()],
                vec!["joint_pos".into(), "joint_vel".into()]
            ]
        );
        for variant in OBJECTIVE_VARIANTS {
            assert!(
                objective.configure(&base, variant, 0).unwrap().validate().is_ok(),
                "{variant}"
            );
        }
        assert!(objective.configure(&base, "diayn-9", 0).is_err());
    }
}
