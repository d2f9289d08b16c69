//! A task solved, measured: every env runs one whole episode under a controller (a trained flat
//! or high-level policy acting with its mean, or the zero-shot skill library), and the task's
//! own terms, summed step by step of the robot, give the success of each goal and the tracking
//! error of each command.

use std::fmt::Write as _;

use super::audit::AuditLimits;
use super::config::EvalConfig;
use super::locomotion::{sector, TRAVEL_SECTORS};
use super::rollout::EvalError;
use super::skills::EvaluatedSkills;
use super::task_audit::TaskAudit;
use crate::envs::{ActionSpace, PhysicsSample, VecEnv};
use crate::tasks::{into_heading_frame, TaskKind};
use crate::trained::{SkillPolicy, TrainedPolicy};

/// What chooses each env's action from its observation.
pub trait Controller {
    /// One action per row of `obs` (`envs` × |o^p|) in `space`.
    fn act(&mut self, obs: &[f32], envs: usize, space: ActionSpace) -> Vec<f32>;
}

/// A trained task policy, acting with its mean (a categorical one with its most likely choice).
pub struct PolicyController(pub TrainedPolicy);

impl Controller for PolicyController {
    fn act(&mut self, obs: &[f32], envs: usize, space: ActionSpace) -> Vec<f32> {
        let outputs = self.0.act(obs, &vec![0; envs]);
        match space {
            ActionSpace::Continuous(_) => outputs,
            ActionSpace::Discrete(n) => outputs
                .chunks(n)
                .map(|logits| {
                    let best = (0..n).max_by(|&a, &b| logits[a].total_cmp(&logits[b])).unwrap_or(0);
                    best as f32
                })
                .collect(),
        }
    }
}

/// One skill of a library: how a consumer chooses it, and what it was measured to do.
#[derive(Debug, Clone, PartialEq)]
pub struct LibrarySkill {
    pub skill: usize,
    /// The action that picks it in the skill env: its index, or its z.
    pub choice: Vec<f32>,
    /// Its mean body-frame velocity (v_x, v_y, ω_z) over its evaluation rollout.
    pub velocity: [f64; 3],
}

/// The zero-shot controller: for a command, the skill whose mean body-frame velocity is nearest;
/// for a goal, the skill whose planar velocity goes fastest toward it (in the robot's frame).
pub struct SkillLibrary {
    pub skills: Vec<LibrarySkill>,
    pub kind: TaskKind,
    /// The task's observation: the last `task_obs` values of each row of o^p.
    task_obs: usize,
}

/// The box of velocities (v_x, v_y, ω_z) a repertoire's skills span: each component's
/// [lowest, highest] over its skills' mean velocities.
pub type VelocityRange = [[f64; 2]; 3];

impl SkillLibrary {
    /// The skills of `policy` that stay up in its evaluation rollout (all of them if none does),
    /// each with its measured velocity.
    pub fn measure(policy: &TrainedPolicy, eval: &EvalConfig, kind: TaskKind) -> Result<Self, EvalError> {
        let evaluated = EvaluatedSkills::new(policy, &policy.config.env, eval)?;
        let all: Vec<LibrarySkill> = evaluated
            .audits
            .iter()
            .enumerate()
            .map(|(k, audit)| LibrarySkill {
                skill: k,
                choice: match policy.skill_space() {
                    ActionSpace::Discrete(_) => vec![k as f32],
                    ActionSpace::Continuous(_) => policy.code(k),
                },
                velocity: audit.body_velocity,
            })
            .collect();
        let standing: Vec<LibrarySkill> = all
            .iter()
            .zip(&evaluated.trajectories)
            .filter(|(_, t)| t.fell_at.is_none())
            .map(|(s, _)| s.clone())
            .collect();
        if all.is_empty() {
            return Err(EvalError::Usage(
                "a skill library needs at least one skill to choose from".into(),
            ));
        }
        Ok(Self::new(if standing.is_empty() { all } else { standing }, kind))
    }

    pub fn new(skills: Vec<LibrarySkill>, kind: TaskKind) -> Self {
        let task_obs = match kind {
            TaskKind::Velocity => 3,
            TaskKind::Goal => 2,
        };
        Self { skills, kind, task_obs }
    }

    /// What the skills span.
    pub fn velocity_range(&self) -> VelocityRange {
        let mut range = [[f64::INFINITY, f64::NEG_INFINITY]; 3];
        for s in &self.skills {
            for (r, v) in range.iter_mut().zip(s.velocity) {
                *r = [r[0].min(v), r[1].max(v)];
            }
        }
        range
    }

    /// The skill for one task observation: a command (v_x, v_y, ω_z), or the goal's offset in
    /// the robot's frame.
    pub fn choose(&self, task: &[f32]) -> &LibrarySkill {
        let score = |s: &LibrarySkill| -> f64 {
            let v = s.velocity;
            match self.kind {
                TaskKind::Velocity => -(0..3).map(|i| (v[i] - task[i] as f64).powi(2)).sum::<f64>(),
                TaskKind::Goal => {
                    let (x, y) = (task[0] as f64, task[1] as f64);
                    (v[0] * x + v[1] * y) / x.hypot(y).max(1e-9)
                }
            }
        };
        self.skills
            .iter()
            .max_by(|a, b| score(a).total_cmp(&score(b)))
            .expect("a library has skills")
    }
}

impl Controller for SkillLibrary {
    fn act(&mut self, obs: &[f32], envs: usize, _space: ActionSpace) -> Vec<f32> {
        let row = obs.len() / envs;
        obs.chunks(row)
            .flat_map(|o| self.choose(&o[row - self.task_obs..]).choice.clone())
            .collect()
    }
}

/// One episode of one env, as the task's terms measured it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TaskEpisode {
    pub fell: bool,
    /// Steps of the robot the episode lasted.
    pub steps: f64,
    /// Goal: whether it was reached, and the goal's direction in the robot's frame at the start (rad).
    pub reached: bool,
    pub goal_direction: f64,
    /// The trunk's planar path from the start (world frame, one point per step of the
    /// controller), and the goal relative to the start.
    pub path: Vec<[f64; 2]>,
    pub goal: [f64; 2],
    /// The point of `path` at which the goal was first reached.
    pub arrived_at: Option<usize>,
    /// Velocity: the summed planar speed error (m/s), yaw-rate error (rad/s) and steps within tolerance.
    pub lin_vel_error: f64,
    pub yaw_rate_error: f64,
    pub within_tolerance: f64,
    /// Of a recorded episode (`run_task_episodes`' `record`), at each step of the robot: MuJoCo's
    /// qpos, and the command (v_x, v_y, ω_z) of a velocity task; and every physics step.
    pub states: Vec<Vec<f64>>,
    pub commands: Vec<[f64; 3]>,
    pub physics: Vec<PhysicsSample>,
}

/// One command as it was tracked over one high-level step: for the per-command breakdown.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandSample {
    pub command: [f64; 3],
    pub lin_vel_error: f64,
    pub steps: f64,
}

/// Every env of `env` for one whole episode under `controller`; the first `record` envs' states
/// are kept in their episodes, for drawing them.
pub fn run_task_episodes(
    env: &mut dyn VecEnv,
    controller: &mut dyn Controller,
    kind: TaskKind,
    record: usize,
) -> Result<(Vec<TaskEpisode>, Vec<CommandSample>), EvalError> {
    let terms = env.reward_terms().to_vec();
    let column = |name: &str| {
        terms.iter().position(|t| *t == name).ok_or_else(|| {
            EvalError::Usage(format!(
                "the task env has no `{name}` term (its terms: {})",
                terms.join(", ")
            ))
        })
    };
    let steps_col = column("task_steps")?;
    let (n, d, space) = (env.num_envs(), env.policy_obs_size(), env.action_space());
    let task_obs = match kind {
        TaskKind::Velocity => 3,
        TaskKind::Goal => 2,
    };
    env.record_states(record).map_err(|e| EvalError::Usage(e.to_string()))?;
    let inner_steps = env.inner_steps() as usize;
    let first = env.reset();
    let mut obs = first.obs_policy.clone();
    let mut episodes = vec![TaskEpisode::default(); n];
    let mut starts = vec![[0.0; 2]; n];
    for (i, (episode, o)) in episodes.iter_mut().zip(obs.chunks(d)).enumerate() {
        let g = &o[d - task_obs..];
        episode.goal_direction = (g[1] as f64).atan2(g[0] as f64);
        starts[i] = [
            first.planar_position[2 * i] as f64,
            first.planar_position[2 * i + 1] as f64,
        ];
        episode.path.push([0.0; 2]);
        if kind == TaskKind::Goal {
            // The goal is given in the robot's frame: back into the world's.
            let world = into_heading_frame([g[0] as f64, g[1] as f64], -first.heading[i] as f64);
            episode.goal = world;
        }
    }
    let mut samples = Vec::new();
    let mut running = vec![true; n];
    let columns = match kind {
        TaskKind::Goal => vec![column("goal_reached")?],
        TaskKind::Velocity => vec![
            column("lin_vel_error")?,
            column("yaw_rate_error")?,
            column("within_tolerance")?,
        ],
    };
    while running.iter().any(|&r| r) {
        let actions = controller.act(&obs, n, space);
        let step = env.step(&actions)?;
        let width = terms.len();
        for i in 0..n {
            if !running[i] {
                continue;
            }
            let row = &step.reward_terms[i * width..(i + 1) * width];
            let e = &mut episodes[i];
            e.steps += row[steps_col] as f64;
            match kind {
                TaskKind::Goal => {
                    if row[columns[0]] > 0.0 && !e.reached {
                        e.reached = true;
                        e.arrived_at = Some(e.path.len());
                    }
                }
                TaskKind::Velocity => {
                    e.lin_vel_error += row[columns[0]] as f64;
                    e.yaw_rate_error += row[columns[1]] as f64;
                    e.within_tolerance += row[columns[2]] as f64;
                    let c = &obs[(i + 1) * d - task_obs..(i + 1) * d];
                    let command = [c[0] as f64, c[1] as f64, c[2] as f64];
                    samples.push(CommandSample {
                        command,
                        lin_vel_error: row[columns[0]] as f64,
                        steps: row[steps_col] as f64,
                    });
                    if i < record {
                        e.commands.extend(std::iter::repeat_n(command, inner_steps));
                    }
                }
            }
            let p = &step.final_planar_position[2 * i..2 * i + 2];
            e.path.push([p[0] as f64 - starts[i][0], p[1] as f64 - starts[i][1]]);
            if step.done(i) {
                e.fell = step.terminated[i];
                running[i] = false;
            }
        }
        obs.copy_from_slice(&step.obs_policy);
    }
    for (e, mut recording) in episodes.iter_mut().zip(env.take_recordings()) {
        // What was recorded after the last step is the next episode's.
        recording.truncate(e.steps as usize);
        e.commands.truncate(e.steps as usize);
        e.states = recording.states;
        e.physics = recording.physics;
    }
    env.record_states(0).map_err(|e| EvalError::Usage(e.to_string()))?;
    Ok((episodes, samples))
}

/// What a task's episodes add up to.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSummary {
    pub kind: TaskKind,
    pub episodes: usize,
    pub fell: f64,
    /// Goal: the share of episodes that reached it, and per direction of the goal at the start
    /// (of `TRAVEL_SECTORS`, 0 = ahead, counter-clockwise): (episodes, reached).
    pub success: f64,
    pub by_direction: Vec<(usize, usize)>,
    /// Velocity: the mean planar speed error per step (m/s), the mean yaw-rate error (rad/s),
    /// the share of steps within tolerance, and the mean error per commanded v_x bin.
    pub lin_vel_error: f64,
    pub yaw_rate_error: f64,
    pub within_tolerance: f64,
    pub by_forward_command: Vec<(f64, f64, f64)>,
    /// Velocity, measured by a repertoire: the mean planar speed error over the steps whose
    /// command lies in the skills' velocity range (NaN where none does), and the share of steps
    /// that do; and that range.
    pub in_range: Option<(f64, f64)>,
    pub skill_range: Option<VelocityRange>,
    /// The physics audit of the recorded episodes (`TaskSummary::audited`).
    pub audit: Option<TaskAudit>,
    /// The episodes themselves.
    pub measured: Vec<TaskEpisode>,
}

impl TaskSummary {
    pub fn new(kind: TaskKind, episodes: &[TaskEpisode], samples: &[CommandSample]) -> Self {
        let n = episodes.len().max(1) as f64;
        let steps: f64 = episodes.iter().map(|e| e.steps).sum::<f64>().max(1.0);
        let mut by_direction = vec![(0, 0); TRAVEL_SECTORS];
        for e in episodes {
            let s = sector(e.goal_direction.cos(), e.goal_direction.sin());
            by_direction[s].0 += 1;
            by_direction[s].1 += usize::from(e.reached);
        }
        Self {
            kind,
            episodes: episodes.len(),
            fell: episodes.iter().filter(|e| e.fell).count() as f64 / n,
            success: episodes.iter().filter(|e| e.reached).count() as f64 / n,
            by_direction,
            lin_vel_error: episodes.iter().map(|e| e.lin_vel_error).sum::<f64>() / steps,
            yaw_rate_error: episodes.iter().map(|e| e.yaw_rate_error).sum::<f64>() / steps,
            within_tolerance: episodes.iter().map(|e| e.within_tolerance).sum::<f64>() / steps,
            by_forward_command: forward_bins(samples),
            in_range: None,
            skill_range: None,
            audit: None,
            measured: episodes.to_vec(),
        }
    }

    /// With the physics audit of the episodes that recorded their physics steps (`TaskAudit::of`);
    /// the recorded steps are then dropped.
    pub fn audited(mut self, limits: &AuditLimits) -> Self {
        self.audit = Some(TaskAudit::of(
            self.measured.iter().map(|e| e.physics.as_slice()),
            limits,
        ));
        self.measured.iter_mut().for_each(|e| e.physics = Vec::new());
        self
    }

    /// With the error over the commands inside `range` (the skills' velocity range).
    pub fn within_range(mut self, range: &VelocityRange, samples: &[CommandSample]) -> Self {
        let inside = |c: &[f64; 3]| c.iter().zip(range).all(|(v, [lo, hi])| (lo..=hi).contains(&v));
        let (mut steps, mut error, mut all) = (0.0, 0.0, 0.0);
        for s in samples {
            all += s.steps;
            if inside(&s.command) {
                steps += s.steps;
                error += s.lin_vel_error;
            }
        }
        self.in_range = Some((if steps > 0.0 { error / steps } else { f64::NAN }, steps / all.max(1.0)));
        self.skill_range = Some(*range);
        self
    }

    /// A markdown summary, headed by `title`.
    pub fn markdown(&self, title: &str) -> String {
        let mut out = format!(
            "# {title}\n\n{} episodes of one env each; {:.1} % fell.\n\n",
            self.episodes,
            100.0 * self.fell
        );
        match self.kind {
            TaskKind::Goal => {
                let _ = writeln!(out, "Goals reached: **{:.1} %**\n", 100.0 * self.success);
                out.push_str("| goal direction at the start (robot frame) | episodes | reached |\n|---|---:|---:|\n");
                for (s, (count, reached)) in self.by_direction.iter().enumerate() {
                    let degrees = s as f64 * 360.0 / TRAVEL_SECTORS as f64;
                    let _ = writeln!(out, "| {degrees:.0}° | {count} | {reached} |");
                }
            }
            TaskKind::Velocity => {
                let _ = writeln!(
                    out,
                    "Mean planar speed error **{:.3} m/s**, yaw-rate error {:.3} rad/s; within tolerance {:.1} % of the time.\n",
                    self.lin_vel_error,
                    self.yaw_rate_error,
                    100.0 * self.within_tolerance
                );
                if let Some(range) = &self.skill_range {
                    let _ = writeln!(out, "The skills' velocity range: {}.\n", range_text(range));
                }
                match self.in_range {
                    Some((error, share)) if share > 0.0 => {
                        let _ = writeln!(
                            out,
                            "On the commands inside the skills' velocity range ({:.1} % of the steps): {error:.3} m/s.\n",
                            100.0 * share
                        );
                    }
                    Some(_) => out.push_str("No command fell inside the skills' velocity range.\n\n"),
                    None => {}
                }
                out.push_str("| commanded v_x (m/s) | steps | mean planar speed error (m/s) |\n|---|---:|---:|\n");
                for (center, steps, error) in &self.by_forward_command {
                    let _ = writeln!(out, "| {center:+.2} | {steps:.0} | {error:.3} |");
                }
            }
        }
        if let Some(audit) = &self.audit {
            out.push('\n');
            out.push_str(&audit.markdown());
        }
        out
    }
}

/// A velocity range as its three intervals: v_x, v_y in m/s, ω_z in rad/s.
pub fn range_text(range: &VelocityRange) -> String {
    let [x, y, z] = range;
    format!(
        "v_x [{:+.2}, {:+.2}] m/s, v_y [{:+.2}, {:+.2}] m/s, ω_z [{:+.2}, {:+.2}] rad/s",
        x[0], x[1], y[0], y[1], z[0], z[1]
    )
}

/// The mean planar speed error per bin of commanded v_x (5 bins over the commands seen):
/// (bin centre, steps, error).
fn forward_bins(samples: &[CommandSample]) -> Vec<(f64, f64, f64)> {
    const BINS: usize = 5;
    if samples.is_empty() {
        return Vec::new();
    }
    let lo = samples.iter().map(|s| s.command[0]).fold(f64::INFINITY, f64::min);
    let hi = samples.iter().map(|s| s.command[0]).fold(f64::NEG_INFINITY, f64::max);
    let width = ((hi - lo) / BINS as f64).max(1e-9);
    let mut bins = vec![(0.0, 0.0); BINS];
    for s in samples {
        let b = (((s.command[0] - lo) / width) as usize).min(BINS - 1);
        bins[b].0 += s.steps;
        bins[b].1 += s.lin_vel_error;
    }
    bins.iter()
        .enumerate()
        .filter(|(_, (steps, _))| *steps > 0.0)
        .map(|(b, (steps, error))| (lo + (b as f64 + 0.5) * width, *steps, error / steps))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    fn skill(k: usize, velocity: [f64; 3]) -> LibrarySkill {
        LibrarySkill {
            skill: k,
            choice: vec![k as f32],
            velocity,
        }
    }

    #[test]
    fn the_library_picks_the_nearest_velocity_and_the_skill_heading_for_the_goal() {
        let skills = vec![
            skill(0, [1.0, 0.0, 0.0]),
            skill(1, [-0.8, 0.0, 0.0]),
            skill(2, [0.0, 0.5, 0.8]),
        ];
        let velocity = SkillLibrary::new(skills.clone(), TaskKind::Velocity);
        assert_eq!(velocity.choose(&[0.7, 0.1, 0.0]).skill, 0);
        assert_eq!(velocity.choose(&[0.0, 0.3, 1.0]).skill, 2);
        let mut goal = SkillLibrary::new(skills, TaskKind::Goal);
        assert_eq!(goal.choose(&[-2.0, 0.2]).skill, 1, "behind: the backward skill");
        assert_eq!(goal.choose(&[0.1, 3.0]).skill, 2, "to the left");
        // Two envs' rows, the goal in each row's last two values.
        let obs = [9.0, 2.0, 0.0, 9.0, 0.0, 1.0];
        assert_eq!(goal.act(&obs, 2, ActionSpace::Discrete(3)), vec![0.0, 2.0]);
    }

    #[test]
    fn summaries_count_steps_of_the_robot_and_goals_by_direction() {
        let episodes = [
            TaskEpisode {
                steps: 100.0,
                reached: true,
                goal_direction: 0.1,
                lin_vel_error: 10.0,
                within_tolerance: 50.0,
                ..Default::default()
            },
            TaskEpisode {
                steps: 300.0,
                fell: true,
                goal_direction: TAU / 2.0,
                lin_vel_error: 50.0,
                within_tolerance: 50.0,
                ..Default::default()
            },
        ];
        let s = TaskSummary::new(TaskKind::Goal, &episodes, &[]);
        assert_eq!((s.success, s.fell), (0.5, 0.5));
        assert_eq!((s.by_direction[0], s.by_direction[4]), ((1, 1), (1, 0)));
        assert!((s.lin_vel_error - 0.15).abs() < 1e-12 && (s.within_tolerance - 0.25).abs() < 1e-12);
        assert!(s.markdown("t").contains("50.0 %"));
    }

    #[test]
    fn the_error_in_the_skills_range_leaves_out_the_commands_outside_it() {
        let library = SkillLibrary::new(
            vec![skill(0, [1.0, 0.0, -0.5]), skill(1, [-0.5, 0.2, 0.5])],
            TaskKind::Velocity,
        );
        let range = library.velocity_range();
        assert_eq!(range, [[-0.5, 1.0], [0.0, 0.2], [-0.5, 0.5]]);
        let sample = |command, error| CommandSample {
            command,
            lin_vel_error: error,
            steps: 10.0,
        };
        let samples = [sample([0.5, 0.1, 0.0], 1.0), sample([0.5, 0.4, 0.0], 9.0)];
        let s = TaskSummary::new(TaskKind::Velocity, &[], &samples).within_range(&range, &samples);
        assert_eq!(
            s.in_range,
            Some((0.1, 0.5)),
            "one command of two inside, 1 m/s summed over 10 steps"
        );
        assert_eq!(s.skill_range, Some(range));
        assert!(
            s.markdown("t").contains("v_x [-0.50, +1.00] m/s"),
            "{}",
            s.markdown("t")
        );
        let outside = [sample([0.5, 0.4, 0.0], 9.0)];
        let none = TaskSummary::new(TaskKind::Velocity, &[], &outside).within_range(&range, &outside);
        assert!(none.in_range.unwrap().0.is_nan());
        assert!(
            none.markdown("t").contains("No command fell inside"),
            "{}",
            none.markdown("t")
        );
    }
}
