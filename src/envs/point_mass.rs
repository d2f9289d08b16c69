//! A 2-D point mass behind the same `VecEnv` trait: seconds of compute where a robot needs
//! minutes, for testing the algorithms (PPO on a goal task, skills that separate).
//!
//! State p, v ∈ R²; action F ∈ [−F_max, F_max]²; v ← v + dt (F − c v)/m, p ← p + dt v, with walls
//! at ±arena. o^m = [p, v]; o^p = o^m, plus g − p when the goal reward is on.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::config::PointMassConfig;
use super::layout::ObsLayout;
use super::randomization::uniform;
use super::vec_env::{EnvError, StepBuffers, StepRow, VecEnv};
use crate::validate::ConfigError;
use rayon::prelude::*;

const MOTION_OBS: usize = 4;
/// Spread of the start position around the origin, in m.
const START_NOISE: f64 = 0.05;

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct Body {
    p: [f64; 2],
    v: [f64; 2],
    goal: [f64; 2],
    steps: usize,
}

pub struct PointMassVecEnv {
    config: PointMassConfig,
    bodies: Vec<Body>,
    rngs: Vec<ChaCha8Rng>,
    buffers: StepBuffers,
    layout: ObsLayout,
}

impl PointMassVecEnv {
    pub fn new(config: &PointMassConfig, seed: u64) -> Result<Self, ConfigError> {
        config.validate()?;
        let n = config.num_envs;
        let rngs = (0..n as u64)
            .map(|i| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(i);
                rng
            })
            .collect();
        let policy_obs = MOTION_OBS + if config.goal_reward { 2 } else { 0 };
        let reward_terms = usize::from(config.goal_reward);
        let empty = Body {
            p: [0.0; 2],
            v: [0.0; 2],
            goal: [0.0; 2],
            steps: 0,
        };
        let mut env = Self {
            config: config.clone(),
            bodies: vec![empty; n],
            rngs,
            buffers: StepBuffers::new(n, policy_obs, MOTION_OBS, reward_terms),
            layout: ObsLayout::from_lengths(&[("position", 2), ("velocity", 2)]),
        };
        env.reset();
        Ok(env)
    }

    /// Positions of all envs, N × 2.
    pub fn positions(&self) -> Vec<[f64; 2]> {
        self.bodies.iter().map(|b| b.p).collect()
    }

    fn reset_body(&mut self, i: usize) {
        reset_body(&mut self.bodies[i], &mut self.rngs[i], &self.config);
    }

    fn rows(&self, i: usize) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
        let np = self.policy_obs_size();
        (i * np..(i + 1) * np, i * MOTION_OBS..(i + 1) * MOTION_OBS)
    }
}

/// A new episode: near the origin, at rest, with a fresh goal.
fn reset_body(body: &mut Body, rng: &mut ChaCha8Rng, config: &PointMassConfig) {
    let r = config.goal_range;
    *body = Body {
        p: [
            uniform(rng, -START_NOISE, START_NOISE),
            uniform(rng, -START_NOISE, START_NOISE),
        ],
        v: [0.0; 2],
        goal: [uniform(rng, -r, r), uniform(rng, -r, r)],
        steps: 0,
    };
}

/// One step of one point mass, its observations, reward and automatic reset.
fn step_body(c: &PointMassConfig, body: &mut Body, rng: &mut ChaCha8Rng, force: &[f32], row: StepRow) {
    *row.diverged = !force.iter().all(|f| f.is_finite());
    if *row.diverged {
        reset_body(body, rng, c);
    } else {
        for (axis, force) in force.iter().enumerate() {
            let f = (*force as f64).clamp(-c.max_force, c.max_force);
            body.v[axis] += c.dt * (f - c.drag * body.v[axis]) / c.mass;
            body.p[axis] += c.dt * body.v[axis];
            if body.p[axis].abs() > c.arena {
                body.p[axis] = body.p[axis].clamp(-c.arena, c.arena);
                body.v[axis] = 0.0;
            }
        }
        body.steps += 1;
    }
    body.write_obs(c.goal_reward, row.final_obs_policy, row.final_obs_motion);
    body.write_position(row.final_planar_position);
    if c.goal_reward {
        let distance = ((body.goal[0] - body.p[0]).powi(2) + (body.goal[1] - body.p[1]).powi(2)).sqrt();
        row.reward_terms[0] = if *row.diverged { 0.0 } else { -distance as f32 };
    }
    *row.terminated = *row.diverged;
    *row.truncated = !*row.diverged && body.steps >= c.episode_steps;
    if *row.truncated {
        reset_body(body, rng, c);
        body.write_obs(c.goal_reward, row.obs_policy, row.obs_motion);
        body.write_position(row.planar_position);
    } else {
        row.obs_policy.copy_from_slice(row.final_obs_policy);
        row.obs_motion.copy_from_slice(row.final_obs_motion);
        row.planar_position.copy_from_slice(row.final_planar_position);
    }
}

impl Body {
    fn write_position(&self, out: &mut [f32]) {
        out[0] = self.p[0] as f32;
        out[1] = self.p[1] as f32;
    }

    fn write_obs(&self, with_goal: bool, policy: &mut [f32], motion: &mut [f32]) {
        let b = self;
        let m = [b.p[0], b.p[1], b.v[0], b.v[1]];
        for (o, v) in motion.iter_mut().zip(m) {
            *o = v as f32;
        }
        policy[..MOTION_OBS].copy_from_slice(motion);
        if with_goal {
            policy[4] = (b.goal[0] - b.p[0]) as f32;
            policy[5] = (b.goal[1] - b.p[1]) as f32;
        }
    }
}

impl VecEnv for PointMassVecEnv {
    fn num_envs(&self) -> usize {
        self.bodies.len()
    }

    fn motion_layout(&self) -> &ObsLayout {
        &self.layout
    }

    fn policy_obs_size(&self) -> usize {
        self.buffers.obs_policy.len() / self.bodies.len()
    }

    fn action_size(&self) -> usize {
        2
    }

    fn reward_terms(&self) -> &[&'static str] {
        if self.config.goal_reward {
            &["goal_distance"]
        } else {
            &[]
        }
    }

    fn step_dt(&self) -> f64 {
        self.config.dt
    }

    fn reset(&mut self) -> &StepBuffers {
        for i in 0..self.bodies.len() {
            self.reset_body(i);
            let (p, m) = self.rows(i);
            let b = &mut self.buffers;
            self.bodies[i].write_obs(
                self.config.goal_reward,
                &mut b.obs_policy[p.clone()],
                &mut b.obs_motion[m.clone()],
            );
            b.final_obs_policy[p.clone()].copy_from_slice(&b.obs_policy[p]);
            b.final_obs_motion[m.clone()].copy_from_slice(&b.obs_motion[m]);
            self.bodies[i].write_position(&mut b.planar_position[2 * i..2 * i + 2]);
            b.final_planar_position[2 * i..2 * i + 2].copy_from_slice(&b.planar_position[2 * i..2 * i + 2]);
        }
        let b = &mut self.buffers;
        b.reward_terms.fill(0.0);
        b.terminated.fill(false);
        b.truncated.fill(false);
        b.diverged.fill(false);
        &self.buffers
    }

    fn step(&mut self, actions: &[f32]) -> Result<&StepBuffers, EnvError> {
        self.check_actions(actions)?;
        let c = &self.config;
        let rows = self.buffers.par_rows_mut();
        (
            self.bodies.par_iter_mut(),
            self.rngs.par_iter_mut(),
            actions.par_chunks(2),
            rows,
        )
            .into_par_iter()
            .for_each(|(body, rng, force, row)| step_body(c, body, rng, force, row));
        Ok(&self.buffers)
    }

    fn divergence_resets(&self) -> u64 {
        0
    }

    fn snapshot(&self) -> Vec<u8> {
        bincode::serialize(&(&self.bodies, &self.rngs)).expect("point-mass state serializes")
    }

    fn restore(&mut self, snapshot: &[u8]) -> Result<&StepBuffers, EnvError> {
        let (bodies, rngs): (Vec<Body>, Vec<ChaCha8Rng>) = bincode::deserialize(snapshot)
            .map_err(|e| EnvError::Snapshot(format!("unreadable point-mass snapshot: {e}")))?;
        if bodies.len() != self.bodies.len() {
            return Err(EnvError::Snapshot(format!(
                "the snapshot holds {} envs, this env has {}",
                bodies.len(),
                self.bodies.len()
            )));
        }
        (self.bodies, self.rngs) = (bodies, rngs);
        for i in 0..self.bodies.len() {
            let (p, m) = self.rows(i);
            let b = &mut self.buffers;
            self.bodies[i].write_obs(self.config.goal_reward, &mut b.obs_policy[p], &mut b.obs_motion[m]);
            self.bodies[i].write_position(&mut b.planar_position[2 * i..2 * i + 2]);
        }
        Ok(&self.buffers)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(goal_reward: bool) -> PointMassVecEnv {
        let config = PointMassConfig {
            num_envs: 3,
            goal_reward,
            ..Default::default()
        };
        PointMassVecEnv::new(&config, 7).unwrap()
    }

    #[test]
    fn a_constant_force_accelerates_then_the_wall_stops_it() {
        let mut env = env(false);
        let start = env.positions()[0];
        let step = env.step(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
        // v = dt · F / m = 0.1 m/s after the first step.
        assert!((step.obs_motion[2] - 0.1).abs() < 1e-6);
        assert!((env.positions()[0][0] - start[0] - 0.01).abs() < 1e-9);
        for _ in 0..45 {
            env.step(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
        }
        assert_eq!(env.positions()[0][0], 2.0, "the wall at +arena holds the mass");
        assert!(env.positions()[1][0].abs() < START_NOISE, "env 1 got no force");
    }

    #[test]
    fn episodes_truncate_on_time_and_restart() {
        let mut env = env(true);
        assert_eq!(env.policy_obs_size(), 6);
        for t in 1..=50 {
            let step = env.step(&[0.5; 6]).unwrap();
            assert_eq!(step.truncated[0], t == 50, "step {t}");
            assert!(!step.terminated[0]);
            assert!(step.reward_terms[0] <= 0.0);
        }
        assert!(env.positions()[0][0].abs() < START_NOISE, "reset to the start");
    }

    #[test]
    fn a_nan_action_resets_only_that_env() {
        let mut env = env(false);
        env.step(&[1.0; 6]).unwrap();
        let step = env.step(&[f32::NAN, 0.0, 1.0, 1.0, 1.0, 1.0]).unwrap();
        assert_eq!(step.diverged, vec![true, false, false]);
        assert!(step.obs_motion.iter().all(|v| v.is_finite()));
        assert!(step.obs_motion[6] > 0.0, "env 1 keeps moving");
    }
}
