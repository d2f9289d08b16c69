//! `[env.randomization]`: which physics and sensing terms are drawn at every episode start (or,
//! for observation noise, at every step), and from what range. Every term is off by default and
//! carries its default range, so `--set env.randomization.<term>.enabled=true` switches it on at
//! that range.

use serde::{Deserialize, Serialize};

use crate::validate::{check, ConfigError};

/// A term of domain randomization: off, or a uniform draw from `range` at every episode start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Randomized {
    pub enabled: bool,
    pub range: [f64; 2],
}

impl Randomized {
    const fn off(lo: f64, hi: f64) -> Self {
        Self {
            enabled: false,
            range: [lo, hi],
        }
    }

    /// This term with whatever a config file or `--set` wrote over it.
    fn patched(self, patch: TermPatch) -> Self {
        Self {
            enabled: patch.enabled.unwrap_or(self.enabled),
            range: patch.range.unwrap_or(self.range),
        }
    }

    fn validate(&self, field: &str, lowest: f64) -> Result<(), ConfigError> {
        let [lo, hi] = self.range;
        check(
            lo.is_finite() && hi.is_finite() && lo <= hi,
            &format!("{field}.range"),
            "must be [low, high] with low <= high",
        )?;
        check(
            lo >= lowest,
            &format!("{field}.range"),
            &format!("must not go below {lowest}"),
        )
    }
}

/// A term as a config file writes it: either key may be left out.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct TermPatch {
    enabled: Option<bool>,
    range: Option<[f64; 2]>,
}

/// Declares the drawn terms once: the config struct, the file form whose missing keys take the
/// term's default, and the defaults.
macro_rules! randomization_terms {
    ($($(#[doc = $doc:literal])* $term:ident: [$lo:expr, $hi:expr],)*) => {
        /// Domain randomization (`[env.randomization]`). Friction, restitution, masses and the
        /// joints' passive terms live in MuJoCo's model, so every env owns its own copy of the
        /// model (an A1 model is a few tens of kB, small beside its MjData); MuJoCo has no
        /// per-contact override hook that is thread-safe (mjcb_contactfilter is process-global).
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(from = "RandomizationFile")]
        pub struct RandomizationConfig {
            $($(#[doc = $doc])* pub $term: Randomized,)*
            /// Random base-velocity pushes.
            pub push: PushConfig,
            /// Noise on the policy's observation o^p at every step.
            pub observation_noise: ObservationNoise,
        }

        #[derive(Debug, Default, Deserialize)]
        #[serde(default, deny_unknown_fields)]
        struct RandomizationFile {
            $($term: TermPatch,)*
            push: PushConfig,
            observation_noise: ObservationNoise,
        }

        impl Default for RandomizationConfig {
            fn default() -> Self {
                RandomizationFile::default().into()
            }
        }

        impl From<RandomizationFile> for RandomizationConfig {
            fn from(file: RandomizationFile) -> Self {
                Self {
                    $($term: Randomized::off($lo, $hi).patched(file.$term),)*
                    push: file.push,
                    observation_noise: file.observation_noise,
                }
            }
        }
    };
}

randomization_terms! {
    /// Sliding friction of every geom (so of every robot–ground contact). legged_gym: [0.5, 1.25].
    friction: [0.5, 1.25],
    /// Contact damping ratio (MuJoCo's solref[1]): MuJoCo has no coefficient of restitution;
    /// a damping ratio below 1 makes contacts bounce, 1 is critically damped. [0.5, 1]: from
    /// bouncy to MuJoCo's default (the paper gives no range).
    restitution: [0.5, 1.0],
    /// Mass added to the trunk in kg. legged_gym: [−1, 1].
    added_base_mass: [-1.0, 1.0],
    /// Scale of every leg link's mass and inertia: the paper's "link masses", ±10 % (the paper
    /// gives no range; ../shared/a1-spec.md).
    link_mass_scale: [0.9, 1.1],
    /// Action delay in whole policy steps, drawn from {low, …, high}: the paper's "action
    /// delays", up to one policy step (20 ms), the usual range (../shared/a1-spec.md).
    action_delay_steps: [0.0, 1.0],
    /// Scale of every motor's saturation effort (one draw per motor; for an ideal motor, of its
    /// effort limit): walk-these-ways' [0.9, 1.1].
    motor_strength: [0.9, 1.1],
    /// Passive joint damping in N·m·s/rad, one draw for every leg joint. From none (the built-in
    /// MJCFs and Isaac Lab's A1 and Go2, where the PD's Kd is the only damping; Unitree's own
    /// MuJoCo files carry 0.1) to MuJoCo Menagerie's 2 (its A1's and Go2's legs).
    joint_damping: [0.0, 2.0],
    /// Dry joint friction (MuJoCo's frictionloss) in N·m, one draw for every leg joint. From
    /// none (the built-in MJCFs, Isaac Lab) to 0.3: Menagerie's A1 and Go2 and Unitree's MuJoCo
    /// files all carry 0.2.
    joint_frictionloss: [0.0, 0.3],
    /// Rotor inertia reflected at the joint (MuJoCo's armature) in kg·m², one draw for every leg
    /// joint: half to twice the 0.01 that Menagerie's, Unitree's and the built-in MJCFs carry.
    joint_armature: [0.005, 0.02],
    /// Factor on the PD's Kp, one draw per episode: RMA's A1 range (Kp 50–60 about 55).
    /// walk-these-ways' Go1 ranges (Kp × [0.8, 1.3], Kd × [0.5, 1.5]) with every other term on
    /// leave one A1 in 64 sagging to 0.197 m, tilted 17°, under zero action (`modskill check
    /// --envs 64 --set seed=1`, every term enabled).
    kp_factor: [0.91, 1.09],
    /// Factor on the PD's Kd, one draw per episode: RMA's A1 range (Kd 0.4–0.8 about 0.6).
    kd_factor: [0.67, 1.33],
}

impl RandomizationConfig {
    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        let p = "env.randomization";
        let non_negative = [
            ("friction", &self.friction),
            ("restitution", &self.restitution),
            ("link_mass_scale", &self.link_mass_scale),
            ("action_delay_steps", &self.action_delay_steps),
            ("motor_strength", &self.motor_strength),
            ("joint_damping", &self.joint_damping),
            ("joint_frictionloss", &self.joint_frictionloss),
            ("joint_armature", &self.joint_armature),
            ("kp_factor", &self.kp_factor),
            ("kd_factor", &self.kd_factor),
        ];
        for (name, term) in non_negative {
            term.validate(&format!("{p}.{name}"), 0.0)?;
        }
        self.added_base_mass.validate(&format!("{p}.added_base_mass"), -4.0)?;
        check(
            self.action_delay_steps
                .range
                .iter()
                .all(|d| d.fract() == 0.0 && *d <= 10.0),
            &format!("{p}.action_delay_steps.range"),
            "must hold whole numbers of policy steps between 0 and 10",
        )?;
        self.push.validate()?;
        self.observation_noise.validate()
    }

    /// Whether any term changes MuJoCo's model (and so needs the per-env copy to be written).
    pub fn changes_model(&self) -> bool {
        [
            self.friction,
            self.restitution,
            self.added_base_mass,
            self.link_mass_scale,
            self.joint_damping,
            self.joint_frictionloss,
            self.joint_armature,
        ]
        .iter()
        .any(|term| term.enabled)
    }
}

/// Random pushes: every `interval_s`, the base's horizontal velocity is set to U(−v, v) per axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PushConfig {
    pub enabled: bool,
    /// Seconds between pushes (legged_gym: 15).
    pub interval_s: f64,
    /// Largest horizontal velocity a push sets, in m/s (legged_gym: 1.0).
    pub max_velocity: f64,
}

impl Default for PushConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            interval_s: 15.0,
            max_velocity: 1.0,
        }
    }
}

impl PushConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        check(
            self.interval_s > 0.0,
            "env.randomization.push.interval_s",
            "must be positive (s)",
        )?;
        check(
            self.max_velocity >= 0.0,
            "env.randomization.push.max_velocity",
            "must be non-negative (m/s)",
        )
    }
}

/// Sensor noise on the policy's observation o^p: at every step each value of a slice gets
/// U(−s, s) with that slice's scale s, in the slice's own units (legged_gym's noise scales at
/// noise level 1). The previous action is not a measurement and gets none; the discriminators
/// and the skill objective keep the clean o^m, since their reward is computed in simulation, not
/// on the robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObservationNoise {
    pub enabled: bool,
    /// Base linear velocity, m/s (body frame).
    pub linear_velocity: f64,
    /// Base angular velocity, rad/s (body frame).
    pub angular_velocity: f64,
    /// Projected gravity (unit vector).
    pub gravity: f64,
    /// Joint position, rad.
    pub joint_position: f64,
    /// Joint velocity, rad/s.
    pub joint_velocity: f64,
}

impl Default for ObservationNoise {
    fn default() -> Self {
        Self {
            enabled: false,
            linear_velocity: 0.1,
            angular_velocity: 0.2,
            gravity: 0.05,
            joint_position: 0.01,
            joint_velocity: 1.5,
        }
    }
}

impl ObservationNoise {
    fn validate(&self) -> Result<(), ConfigError> {
        let scales = [
            ("linear_velocity", self.linear_velocity),
            ("angular_velocity", self.angular_velocity),
            ("gravity", self.gravity),
            ("joint_position", self.joint_position),
            ("joint_velocity", self.joint_velocity),
        ];
        for (name, scale) in scales {
            check(
                scale.is_finite() && scale >= 0.0,
                &format!("env.randomization.observation_noise.{name}"),
                "must be a non-negative noise scale",
            )?;
        }
        Ok(())
    }

    /// The scale of each value of o^m = [v (3), ω (3), g (3), θ − θ_default (n), θ̇ (n)].
    pub fn motion_scales(&self, joints: usize) -> Vec<f32> {
        let mut scales = Vec::with_capacity(9 + 2 * joints);
        for (scale, count) in [
            (self.linear_velocity, 3),
            (self.angular_velocity, 3),
            (self.gravity, 3),
            (self.joint_position, joints),
            (self.joint_velocity, joints),
        ] {
            scales.extend(std::iter::repeat_n(scale as f32, count));
        }
        scales
    }
}
