//! Goal reaching: a point drawn at a distance in [min_distance, radius] of the start, in a
//! uniform direction; rewarded by the progress toward it (the drop in distance, per metre) and
//! a bonus on arrival; reached when the trunk comes within `success_radius` before the
//! episode's end. The policy is told the goal in its own heading frame.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::config::GoalTaskConfig;
use super::task::{into_heading_frame, Pose, Task};

pub struct GoalTask {
    config: GoalTaskConfig,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GoalState {
    /// The goal in the world frame (m).
    pub goal: [f64; 2],
    pub reached: bool,
}

impl GoalTask {
    pub fn new(config: &GoalTaskConfig) -> Self {
        Self { config: config.clone() }
    }

    fn distance(goal: [f64; 2], pose: &Pose) -> f64 {
        (goal[0] - pose.position[0]).hypot(goal[1] - pose.position[1])
    }
}

impl Task for GoalTask {
    type State = GoalState;

    fn obs_size(&self) -> usize {
        2
    }

    fn reward_terms(&self) -> &'static [&'static str] {
        &["goal_progress", "goal_reached", "goal_distance", "task_steps"]
    }

    /// Progress and arrival are paid as they happen, not per second: no dt.
    fn weights(&self, _dt: f64, _scale_by_dt: bool) -> Vec<f64> {
        vec![self.config.progress_weight, self.config.arrival_bonus, 0.0, 0.0]
    }

    fn begin(&self, pose: &Pose, rng: &mut ChaCha8Rng) -> GoalState {
        let c = &self.config;
        let distance = c.min_distance + (c.radius - c.min_distance) * rng.random::<f64>();
        let angle = std::f64::consts::TAU * rng.random::<f64>();
        GoalState {
            goal: [
                pose.position[0] + distance * angle.cos(),
                pose.position[1] + distance * angle.sin(),
            ],
            reached: false,
        }
    }

    fn step(&self, state: &mut GoalState, before: &Pose, after: &Pose, _rng: &mut ChaCha8Rng, terms: &mut [f32]) {
        let (from, to) = (Self::distance(state.goal, before), Self::distance(state.goal, after));
        let arrives = !state.reached && to < self.config.success_radius;
        state.reached |= arrives;
        terms[0] = (from - to) as f32;
        terms[1] = f32::from(arrives);
        terms[2] = to as f32;
        terms[3] = 1.0;
    }

    fn observe(&self, state: &GoalState, pose: &Pose, out: &mut [f32]) {
        let offset = [state.goal[0] - pose.position[0], state.goal[1] - pose.position[1]];
        let [x, y] = into_heading_frame(offset, pose.heading);
        (out[0], out[1]) = (x as f32, y as f32);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn progress_telescopes_arrival_pays_once_and_the_goal_is_seen_in_the_heading_frame() {
        let task = GoalTask::new(&GoalTaskConfig::default());
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let start = Pose::default();
        for _ in 0..50 {
            let d = GoalTask::distance(task.begin(&start, &mut rng).goal, &start);
            assert!((1.0..=3.0).contains(&d), "{d}");
        }
        let mut state = GoalState {
            goal: [2.0, 0.0],
            reached: false,
        };
        let at = |x: f64| Pose {
            position: [x, 0.0],
            ..Default::default()
        };
        let (mut progress, mut arrivals, mut terms) = (0.0, 0.0, [0.0; 4]);
        let path = [0.0, 0.5, 1.0, 1.6, 2.0, 1.9];
        for step in path.windows(2) {
            task.step(&mut state, &at(step[0]), &at(step[1]), &mut rng, &mut terms);
            progress += terms[0];
            arrivals += terms[1];
        }
        assert!((progress - 1.9).abs() < 1e-5, "from 2 m to 0.1 m away: {progress}");
        assert_eq!(arrivals, 1.0, "once, though it stays within 0.5 m");
        assert!(state.reached);
        // Facing +y (heading π/2), a goal at +x is on the robot's right: (0, −2).
        let mut seen = [0.0; 2];
        let facing_y = Pose {
            heading: std::f64::consts::FRAC_PI_2,
            ..Default::default()
        };
        task.observe(&state, &facing_y, &mut seen);
        assert!(seen[0].abs() < 1e-6 && (seen[1] + 2.0).abs() < 1e-6, "{seen:?}");
    }
}
