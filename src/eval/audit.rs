//! The physics audit of a skill: is what it does possible for the real robot? Computed from MuJoCo's
//! own state at the physics rate (every 5 ms step), not from finite differences of the
//! 50 Hz trajectory: joint speeds against the motor's velocity limit, time at the torque limit,
//! mechanical power and cost of transport, stepping frequency, airborne time, and where the
//! robot went in the world: how fast its trunk moves along its track (a skill that circles
//! moves) and how far it got (a skill that circles does not travel).

use std::fmt::Write as _;

use super::config::EvalConfig;
use super::rollout::SkillTrajectory;
use crate::envs::{EnvConfig, PhysicsSample, Robot, RobotModel};

const GRAVITY: f64 = 9.81;

/// A touchdown counts as a step only after this long in the air: shorter breaks of contact are
/// a foot chattering or sliding on the ground, not a swing.
pub const MIN_SWING_S: f64 = 0.02;

/// What the audit measures against.
#[derive(Debug, Clone, PartialEq)]
pub struct AuditLimits {
    /// Each joint's motor velocity limit v_max (rad/s), in policy order.
    pub velocity_limit: Vec<f64>,
    /// The legs' names, in the order of the feet (the robot file's).
    pub legs: Vec<String>,
    /// The robot's total mass (kg), for the cost of transport.
    pub mass: f64,
    /// Seconds per physics step.
    pub physics_dt: f64,
    /// A skill moves when it stays up and its mean world speed exceeds this (m/s); it travels
    /// when its net world speed does.
    pub moving_speed: f64,
    /// A skill is flagged when its joints are at the torque limit more than this fraction of
    /// the physics steps.
    pub saturated_fraction: f64,
}

/// What the physics audit of rollouts of `robot` in `env` (its model `model`) measures against:
/// its motors, its legs and its model's mass.
pub fn audit_limits(env: &EnvConfig, robot: &Robot, model: &RobotModel, eval: &EvalConfig) -> AuditLimits {
    AuditLimits {
        velocity_limit: robot.motors.iter().map(|m| m.velocity_limit).collect(),
        legs: robot.leg_names().into_iter().map(String::from).collect(),
        mass: model.total_mass(),
        physics_dt: env.sim_dt,
        moving_speed: eval.moving_speed,
        saturated_fraction: eval.saturated_fraction,
    }
}

/// Why a skill is not a skill the real robot could perform.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AuditFlag {
    /// The 95th percentile of |q̇_j| / v_max,j over joints and physics steps is above 1.
    OverSpeed,
    /// The joints are at the motors' torque limit most of the time.
    TorqueBound,
}

impl AuditFlag {
    pub fn name(&self) -> &'static str {
        match self {
            AuditFlag::OverSpeed => "over-speed",
            AuditFlag::TorqueBound => "torque-bound",
        }
    }
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct SkillAudit {
    pub skill: usize,
    /// What its physics steps say (up to the fall, if it fell).
    pub physics: PhysicsAudit,
    /// mean power / (m g · net world speed); None for a skill that does not move.
    pub cost_of_transport: Option<f64>,
    pub mean_height: f64,
    /// Horizontal distance between where the rollout started and where it ended (m).
    pub displacement: f64,
    /// displacement / seconds (m/s).
    pub net_speed: f64,
    /// The length of the trunk's horizontal track / seconds (m/s), the track sampled every
    /// `TRACK_SAMPLE_S` so that sway and vibration on the spot do not count as motion.
    pub mean_speed: f64,
    /// Mean body-frame forward and lateral velocity (m/s) and yaw rate (rad/s).
    pub body_velocity: [f64; 3],
    /// Stays up and its mean world speed exceeds `moving_speed`: it walks, runs or circles.
    pub moves: bool,
    /// Stays up and its net world speed exceeds `moving_speed`: it gets somewhere.
    pub travels: bool,
}

/// The spacing of the track points whose chords make a skill's path length (s).
pub const TRACK_SAMPLE_S: f64 = 0.5;

/// The horizontal path length of `start` then `track` (one point per `dt`), through a point every
/// `TRACK_SAMPLE_S` and the last one.
fn path_length(start: [f64; 3], track: &[[f64; 3]], dt: f64) -> f64 {
    let stride = ((TRACK_SAMPLE_S / dt).round() as usize).max(1);
    let mut points: Vec<[f64; 3]> = std::iter::once(start)
        .chain(track.iter().skip(stride - 1).step_by(stride).copied())
        .collect();
    if let Some(&last) = track.last() {
        if points.last() != Some(&last) {
            points.push(last);
        }
    }
    points
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum()
}

/// The q-th quantile (0..1) of `values`, by the nearest rank.
fn quantile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    let rank = ((q * values.len() as f64).ceil() as usize).clamp(1, values.len());
    values[rank - 1]
}

/// What the physics steps of one rollout or episode say of the motors and the feet.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PhysicsAudit {
    /// Seconds audited.
    pub seconds: f64,
    pub joint_speed_p95: f64,
    pub joint_speed_peak: f64,
    /// The 95th percentile of |q̇_j| / v_max,j over joints and physics steps.
    pub speed_over_limit_p95: f64,
    /// Fraction of (joint, physics step) pairs at which the motor gave less than the PD asked.
    pub saturated_fraction: f64,
    /// Mean of Σ_j |τ_j q̇_j| (W).
    pub mean_power: f64,
    /// Steps per second of each foot (the robot file's leg order): touchdowns after a swing of
    /// at least `MIN_SWING_S`.
    pub step_frequency: Vec<f64>,
    /// Changes of ground contact per second of each foot, however brief (chatter included).
    pub contact_changes: Vec<f64>,
    /// Fraction of physics steps with no foot on the ground.
    pub airborne_fraction: f64,
    pub flags: Vec<AuditFlag>,
}

pub fn audit_physics(samples: &[PhysicsSample], limits: &AuditLimits) -> PhysicsAudit {
    let steps = samples.len().max(1) as f64;
    let seconds = samples.len() as f64 * limits.physics_dt;
    let joints = limits.velocity_limit.len() as f64;
    let mut speeds: Vec<f64> = samples
        .iter()
        .flat_map(|s| s.joint_vel.iter().map(|v| v.abs()))
        .collect();
    let mut speed_over_limit: Vec<f64> = samples
        .iter()
        .flat_map(|s| {
            s.joint_vel
                .iter()
                .zip(&limits.velocity_limit)
                .map(|(v, max)| v.abs() / max)
        })
        .collect();
    let joint_speed_peak = speeds.iter().copied().fold(0.0, f64::max);
    let joint_speed_p95 = quantile(&mut speeds, 0.95);
    let speed_over_limit_p95 = quantile(&mut speed_over_limit, 0.95);
    let saturated = samples.iter().flat_map(|s| &s.saturated).filter(|&&b| b).count();
    let saturated_fraction = saturated as f64 / (steps * joints);
    let mean_power = samples
        .iter()
        .map(|s| {
            s.torque
                .iter()
                .zip(&s.joint_vel)
                .map(|(tau, qd)| (tau * qd).abs())
                .sum::<f64>()
        })
        .sum::<f64>()
        / steps;
    let per_second = |count: usize| if seconds > 0.0 { count as f64 / seconds } else { 0.0 };
    let min_swing = (MIN_SWING_S / limits.physics_dt).round() as usize;
    let foot = |s: &PhysicsSample, leg: usize| s.feet & (1 << leg) != 0;
    let legs = 0..limits.legs.len();
    let step_frequency = legs
        .clone()
        .map(|leg| {
            let (mut steps, mut in_air) = (0, 0);
            for s in samples {
                if foot(s, leg) {
                    steps += (in_air >= min_swing) as usize;
                    in_air = 0;
                } else {
                    in_air += 1;
                }
            }
            per_second(steps)
        })
        .collect();
    let contact_changes = legs
        .map(|leg| {
            per_second(
                samples
                    .windows(2)
                    .filter(|w| foot(&w[0], leg) != foot(&w[1], leg))
                    .count(),
            )
        })
        .collect();
    let airborne_fraction = samples.iter().filter(|s| s.feet == 0).count() as f64 / steps;
    let mut flags = Vec::new();
    if speed_over_limit_p95 > 1.0 {
        flags.push(AuditFlag::OverSpeed);
    }
    if saturated_fraction > limits.saturated_fraction {
        flags.push(AuditFlag::TorqueBound);
    }
    PhysicsAudit {
        seconds,
        joint_speed_p95,
        joint_speed_peak,
        speed_over_limit_p95,
        saturated_fraction,
        mean_power,
        step_frequency,
        contact_changes,
        airborne_fraction,
        flags,
    }
}

pub fn audit_skill(t: &SkillTrajectory, limits: &AuditLimits) -> SkillAudit {
    let physics = audit_physics(&t.physics, limits);
    let n = t.motion.len().max(1) as f64;
    let mean_height = t.base_position.iter().map(|p| p[2]).sum::<f64>() / n;
    let end = t.base_position.last().copied().unwrap_or(t.start_position);
    let displacement = (end[0] - t.start_position[0]).hypot(end[1] - t.start_position[1]);
    let rollout_s = t.motion.len() as f64 * t.dt;
    let per_rollout_second = |metres: f64| if rollout_s > 0.0 { metres / rollout_s } else { 0.0 };
    let net_speed = per_rollout_second(displacement);
    let mean_speed = per_rollout_second(path_length(t.start_position, &t.base_position, t.dt));
    let mean_motion = |d: usize| t.motion.iter().map(|m| m[d]).sum::<f64>() / n;
    let stays_up = t.fell_at.is_none();
    let moves = stays_up && mean_speed > limits.moving_speed;
    let travels = stays_up && net_speed > limits.moving_speed;
    let cost_of_transport = moves.then(|| physics.mean_power / (limits.mass * GRAVITY * mean_speed));
    SkillAudit {
        skill: t.skill,
        physics,
        cost_of_transport,
        mean_height,
        displacement,
        net_speed,
        mean_speed,
        body_velocity: [mean_motion(0), mean_motion(1), mean_motion(5)],
        moves,
        travels,
    }
}

/// The skill's flags, comma-separated, or – for none.
pub fn flags_text(a: &SkillAudit) -> String {
    if a.physics.flags.is_empty() {
        "–".to_string()
    } else {
        a.physics.flags.iter().map(|f| f.name()).collect::<Vec<_>>().join(", ")
    }
}

/// The audit as a markdown table, with what each column measures against.
pub fn audit_markdown(audits: &[SkillAudit], limits: &AuditLimits) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "Physics audit, from MuJoCo's state at every {} ms physics step. Flags: **over-speed** when the 95th \
         percentile of |q̇_j| / v_max,j exceeds 1 (the motors' velocity limits v_max: {} rad/s), **torque-bound** when the joints are at \
         the motor's torque limit in more than {:.0} % of (joint, step) pairs. A skill moves when it stays up \
         and its mean world speed (the length of its trunk's horizontal track, sampled every {} s, / time) exceeds {} \
         m/s, and travels when its net world speed (start-to-end displacement / time) does; cost of transport = mean \
         Σ|τ q̇| / (m g v), v the mean world speed, m = {:.2} kg. A step is a touchdown after at least {} ms in the air; contact changes count every \
         make or break of contact (chatter included).\n",
        limits.physics_dt * 1e3,
        per_joint_text(&limits.velocity_limit),
        100.0 * limits.saturated_fraction,
        TRACK_SAMPLE_S,
        limits.moving_speed,
        limits.mass,
        MIN_SWING_S * 1e3
    );
    let _ = writeln!(
        md,
        "| skill | displacement (m) | net / mean world speed (m/s) | body v_x / v_y (m/s), ω_z (rad/s) | joint speed p95 / peak (rad/s) \
         | at torque limit (%) | power (W) | CoT | steps/s per foot | contact changes/s per foot | all feet airborne (%) \
         | height (m) | flags |"
    );
    let _ = writeln!(md, "|---:|---:|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|");
    for a in audits {
        let [vx, vy, wz] = a.body_velocity;
        let _ = writeln!(
            md,
            "| {} | {:.2} | {:.2} / {:.2} | {vx:.2} / {vy:.2}, {wz:.2} | {:.1} / {:.1} | {:.1} | {:.0} | {} | {:.1} | {:.1} | {:.1} | {:.3} | {} |",
            a.skill,
            a.displacement,
            a.net_speed,
            a.mean_speed,
            a.physics.joint_speed_p95,
            a.physics.joint_speed_peak,
            100.0 * a.physics.saturated_fraction,
            a.physics.mean_power,
            a.cost_of_transport.map_or("–".to_string(), |c| format!("{c:.2}")),
            a.physics.step_frequency.iter().sum::<f64>() / 4.0,
            a.physics.contact_changes.iter().sum::<f64>() / 4.0,
            100.0 * a.physics.airborne_fraction,
            a.mean_height,
            flags_text(a)
        );
    }
    let flagged = audits.iter().filter(|a| !a.physics.flags.is_empty()).count();
    let count = |pick: fn(&SkillAudit) -> bool| audits.iter().filter(|a| pick(a)).count();
    let (moving, travelling) = (count(|a| a.moves), count(|a| a.travels));
    let _ = writeln!(
        md,
        "\n{flagged} of {} skills flagged; {moving} move ({travelling} of them travel), {} hold a pose or fall.",
        audits.len(),
        audits.len() - moving
    );
    md
}

/// One figure when every joint has the same, else the list in joint order.
pub fn per_joint_text(values: &[f64]) -> String {
    match values.first() {
        Some(first) if values.iter().all(|v| v == first) => first.to_string(),
        _ => format!("[{}]", values.iter().map(f64::to_string).collect::<Vec<_>>().join(", ")),
    }
}

/// The audit as CSV, one row per skill, every figure in SI units; `legs` name the per-foot columns.
pub fn audit_csv(audits: &[SkillAudit], legs: &[String]) -> String {
    let mut csv = String::from(
        "skill,seconds,displacement_m,net_speed_m_s,mean_speed_m_s,body_v_x,body_v_y,body_w_z,joint_speed_p95,joint_speed_peak,\
         saturated_fraction,mean_power_w,cost_of_transport",
    );
    for leg in legs {
        let _ = write!(csv, ",steps_per_s_{leg}");
    }
    for leg in legs {
        let _ = write!(csv, ",contact_changes_per_s_{leg}");
    }
    csv.push_str(",airborne_fraction,mean_height_m,moves,travels,over_speed,torque_bound\n");
    for a in audits {
        let _ = write!(
            csv,
            "{},{:.3},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.3},{:.3},{:.4},{:.2},{}",
            a.skill,
            a.physics.seconds,
            a.displacement,
            a.net_speed,
            a.mean_speed,
            a.body_velocity[0],
            a.body_velocity[1],
            a.body_velocity[2],
            a.physics.joint_speed_p95,
            a.physics.joint_speed_peak,
            a.physics.saturated_fraction,
            a.physics.mean_power,
            a.cost_of_transport.map_or(String::new(), |c| format!("{c:.4}"))
        );
        for f in a.physics.step_frequency.iter().chain(&a.physics.contact_changes) {
            let _ = write!(csv, ",{f:.3}");
        }
        let _ = writeln!(
            csv,
            ",{:.4},{:.4},{},{},{},{}",
            a.physics.airborne_fraction,
            a.mean_height,
            a.moves as u8,
            a.travels as u8,
            a.physics.flags.contains(&AuditFlag::OverSpeed) as u8,
            a.physics.flags.contains(&AuditFlag::TorqueBound) as u8
        );
    }
    csv
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::PhysicsSample;

    fn limits() -> AuditLimits {
        AuditLimits {
            velocity_limit: vec![21.0; 12],
            legs: ["FR", "FL", "RR", "RL"].map(String::from).to_vec(),
            mass: 12.0,
            physics_dt: 0.005,
            moving_speed: 0.1,
            saturated_fraction: 0.5,
        }
    }

    /// 1 s at 200 Hz: every joint at `speed` rad/s under `torque` N·m, the FR foot touching down
    /// `touchdowns` times, the robot moving 2 m along x.
    fn trajectory(speed: f64, torque: f64, saturated: bool, touchdowns: usize) -> SkillTrajectory {
        let physics = (0..200)
            .map(|i| {
                let period = 200 / touchdowns.max(1);
                let down = touchdowns > 0 && i % period >= period / 2;
                PhysicsSample {
                    joint_vel: vec![speed; 12],
                    torque: vec![torque; 12],
                    saturated: vec![saturated; 12],
                    feet: down as u8 | 0b1110,
                }
            })
            .collect();
        SkillTrajectory {
            skill: 3,
            motion: vec![[1.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, -1.0]; 50],
            base_position: (1..=50).map(|i| [i as f64 * 0.04, 0.0, 0.3]).collect(),
            start_position: [0.0, 0.0, 0.3],
            joint_pos: vec![vec![0.0; 12]; 50],
            qpos: vec![vec![0.0; 19]; 50],
            feet: vec![0b1111; 50],
            fell_at: None,
            dt: 0.02,
            physics,
            ..SkillTrajectory::default()
        }
    }

    #[test]
    fn audit_figures_match_a_hand_computation() {
        let a = audit_skill(&trajectory(10.0, 2.0, false, 4), &limits());
        assert!((a.physics.seconds - 1.0).abs() < 1e-12);
        assert_eq!((a.physics.joint_speed_p95, a.physics.joint_speed_peak), (10.0, 10.0));
        // Σ_j |τ q̇| = 12 · 2 · 10 = 240 W; CoT = 240 / (12 · 9.81 · 2) = 1.019…
        assert!((a.physics.mean_power - 240.0).abs() < 1e-9);
        assert!((a.cost_of_transport.unwrap() - 240.0 / (12.0 * 9.81 * 2.0)).abs() < 1e-9);
        assert!((a.displacement - 2.0).abs() < 1e-12 && (a.net_speed - 2.0).abs() < 1e-12);
        assert!((a.mean_speed - 2.0).abs() < 1e-12, "a straight track: {}", a.mean_speed);
        // The FR foot lands 4 times in 1 s, each after a 125 ms swing (i = 25, 75, 125, 175),
        // and lifts off 3 times in between: 7 contact changes.
        assert!(
            (a.physics.step_frequency[0] - 4.0).abs() < 1e-9,
            "{:?}",
            a.physics.step_frequency
        );
        assert!(
            (a.physics.contact_changes[0] - 7.0).abs() < 1e-9,
            "{:?}",
            a.physics.contact_changes
        );
        assert_eq!((a.physics.step_frequency[1], a.physics.contact_changes[1]), (0.0, 0.0));
        assert_eq!(a.physics.airborne_fraction, 0.0);
        assert!(a.moves && a.travels && a.physics.flags.is_empty());
        assert_eq!(a.body_velocity, [1.0, 0.0, 0.5]);
    }

    #[test]
    fn fast_or_saturated_skills_are_flagged() {
        let fast = audit_skill(&trajectory(-25.0, 1.0, false, 2), &limits());
        assert_eq!(fast.physics.flags, vec![AuditFlag::OverSpeed]);
        let bound = audit_skill(&trajectory(5.0, 33.5, true, 2), &limits());
        assert_eq!(bound.physics.flags, vec![AuditFlag::TorqueBound]);
        assert_eq!(bound.physics.saturated_fraction, 1.0);
    }

    #[test]
    fn over_speed_is_measured_against_each_joints_own_limit() {
        // 20 rad/s on every joint: under the A1's 21 rad/s, but over a Go2 calf's 15.7 (4 of 12
        // joints, so more than 5 % of (joint, step) pairs), while its hips and thighs (30.1) are not.
        let t = trajectory(20.0, 1.0, false, 2);
        assert!(audit_skill(&t, &limits()).physics.flags.is_empty());
        let go2 = AuditLimits {
            velocity_limit: [30.1, 30.1, 15.7].repeat(4),
            ..limits()
        };
        let a = audit_skill(&t, &go2);
        assert_eq!(a.physics.flags, vec![AuditFlag::OverSpeed]);
        assert_eq!(a.physics.joint_speed_p95, 20.0);
        assert_eq!(per_joint_text(&go2.velocity_limit[..3]), "[30.1, 30.1, 15.7]");
        assert_eq!(per_joint_text(&limits().velocity_limit), "21");
    }

    #[test]
    fn contact_chatter_is_not_stepping() {
        // The FR foot breaks contact for one 5 ms step in every ten: 20 breaks, no swing.
        let mut t = trajectory(5.0, 1.0, false, 0);
        for (i, s) in t.physics.iter_mut().enumerate() {
            s.feet = (s.feet & !1) | (i % 10 != 5) as u8;
        }
        let a = audit_skill(&t, &limits());
        assert_eq!(a.physics.step_frequency[0], 0.0);
        assert!(
            (a.physics.contact_changes[0] - 40.0).abs() < 1e-9,
            "{:?}",
            a.physics.contact_changes
        );
    }

    #[test]
    fn a_skill_that_falls_does_not_move() {
        let mut t = trajectory(10.0, 2.0, false, 4);
        t.fell_at = Some(1.0);
        let a = audit_skill(&t, &limits());
        assert!(!a.moves && !a.travels);
    }

    #[test]
    fn a_skill_that_circles_moves_but_does_not_travel() {
        let mut t = trajectory(5.0, 1.0, false, 2);
        // Once around a circle of radius 0.1 m in 1 s: no displacement. Sampled every 0.5 s the
        // track is two diameters, 0.4 m.
        t.base_position = (1..=50)
            .map(|i| {
                let phi = i as f64 / 50.0 * std::f64::consts::TAU;
                [0.1 * phi.sin(), 0.1 - 0.1 * phi.cos(), 0.3]
            })
            .collect();
        let a = audit_skill(&t, &limits());
        assert!(a.displacement < 1e-9, "{}", a.displacement);
        assert!((a.mean_speed - 0.4).abs() < 1e-9, "{}", a.mean_speed);
        assert!(a.moves && !a.travels);
        let power = 12.0 * 1.0 * 5.0;
        assert!((a.cost_of_transport.unwrap() - power / (12.0 * 9.81 * 0.4)).abs() < 1e-9);
        assert_eq!(a.body_velocity[0], 1.0);
    }

    #[test]
    fn swaying_on_the_spot_is_not_motion() {
        let mut t = trajectory(5.0, 1.0, false, 2);
        // A 1 cm sway at 10 Hz, seen at every policy step: about 0.4 m of jitter per second, but the
        // trunk is back where it was at every half-second sample.
        t.base_position = (1..=50)
            .map(|i| [0.01 * (i as f64 / 5.0 * std::f64::consts::TAU).sin(), 0.0, 0.3])
            .collect();
        let a = audit_skill(&t, &limits());
        assert!(a.mean_speed < 1e-9, "{}", a.mean_speed);
        assert!(!a.moves && !a.travels);
    }

    #[test]
    fn quantile_takes_the_nearest_rank() {
        let mut v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile(&mut v, 0.95), 95.0);
        assert_eq!(quantile(&mut [], 0.95), 0.0);
    }
}
