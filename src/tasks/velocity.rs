//! Velocity commands, legged_gym's way: a command (v_x, v_y, ω_z) drawn at each episode start
//! and every `resample_s`, rewarded by exp(−‖v_xy − v*_xy‖² / σ) and exp(−(ω_z − ω*_z)² / σ),
//! measured by the planar speed error and the share of steps within the tolerance.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::config::VelocityTaskConfig;
use super::task::{Pose, Task};

pub struct VelocityTask {
    config: VelocityTaskConfig,
    /// Policy steps between commands.
    resample_steps: usize,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct VelocityState {
    /// (v_x, v_y, ω_z) commanded.
    pub command: [f64; 3],
    steps_left: usize,
}

impl VelocityTask {
    pub fn new(config: &VelocityTaskConfig, dt: f64) -> Self {
        Self {
            config: config.clone(),
            resample_steps: ((config.resample_s / dt).round() as usize).max(1),
        }
    }

    fn draw(&self, rng: &mut ChaCha8Rng) -> [f64; 3] {
        let c = &self.config;
        let mut within = |[lo, hi]: [f64; 2]| lo + (hi - lo) * rng.random::<f64>();
        [within(c.lin_vel_x), within(c.lin_vel_y), within(c.yaw_rate)]
    }
}

impl Task for VelocityTask {
    type State = VelocityState;

    fn obs_size(&self) -> usize {
        3
    }

    fn reward_terms(&self) -> &'static [&'static str] {
        &[
            "tracking_lin_vel",
            "tracking_yaw_rate",
            "lin_vel_error",
            "yaw_rate_error",
            "within_tolerance",
            "task_steps",
        ]
    }

    fn weights(&self, dt: f64, scale_by_dt: bool) -> Vec<f64> {
        let scale = if scale_by_dt { dt } else { 1.0 };
        let c = &self.config;
        vec![c.lin_vel_weight * scale, c.yaw_rate_weight * scale, 0.0, 0.0, 0.0, 0.0]
    }

    fn begin(&self, _pose: &Pose, rng: &mut ChaCha8Rng) -> VelocityState {
        VelocityState {
            command: self.draw(rng),
            steps_left: self.resample_steps,
        }
    }

    fn step(&self, state: &mut VelocityState, _before: &Pose, after: &Pose, rng: &mut ChaCha8Rng, terms: &mut [f32]) {
        let [vx, vy, wz] = state.command;
        let lin_error = ((after.velocity[0] - vx).powi(2) + (after.velocity[1] - vy).powi(2)).sqrt();
        let yaw_error = (after.yaw_rate - wz).abs();
        let sigma = self.config.sigma;
        terms[0] = (-lin_error.powi(2) / sigma).exp() as f32;
        terms[1] = (-yaw_error.powi(2) / sigma).exp() as f32;
        terms[2] = lin_error as f32;
        terms[3] = yaw_error as f32;
        terms[4] = f32::from(lin_error < self.config.tolerance);
        terms[5] = 1.0;
        state.steps_left = state.steps_left.saturating_sub(1);
        if state.steps_left == 0 {
            *state = self.begin(after, rng);
        }
    }

    fn observe(&self, state: &VelocityState, _pose: &Pose, out: &mut [f32]) {
        for (o, c) in out.iter_mut().zip(state.command) {
            *o = c as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn perfect_tracking_pays_one_and_commands_are_redrawn_on_time() {
        let config = VelocityTaskConfig {
            resample_s: 0.1,
            ..Default::default()
        };
        let task = VelocityTask::new(&config, 0.02);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut state = task.begin(&Pose::default(), &mut rng);
        let first = state.command;
        let [vx, vy, wz] = first;
        assert!((-1.0..=1.0).contains(&vx) && (-0.5..=0.5).contains(&vy) && (-1.0..=1.0).contains(&wz));
        let tracking = Pose {
            velocity: [vx, vy],
            yaw_rate: wz,
            ..Default::default()
        };
        let mut terms = [0.0; 6];
        for step in 1..=5 {
            let before = state.command;
            task.step(&mut state, &tracking, &tracking, &mut rng, &mut terms);
            if step < 5 {
                assert_eq!(terms, [1.0, 1.0, 0.0, 0.0, 1.0, 1.0]);
                assert_eq!(state.command, before);
            }
        }
        assert_ne!(state.command, first, "a new command after 0.1 s = 5 steps");
        let off = Pose {
            velocity: [state.command[0] + 0.3, state.command[1] + 0.4],
            yaw_rate: state.command[2],
            ..Default::default()
        };
        task.step(&mut state, &off, &off, &mut rng, &mut terms);
        assert!((terms[2] - 0.5).abs() < 1e-6 && terms[4] == 0.0);
        assert!((terms[0] - (-0.25f32 / 0.25).exp()).abs() < 1e-6);
        assert_eq!(task.weights(0.02, true)[..2], [0.02, 0.01]);
    }
}
