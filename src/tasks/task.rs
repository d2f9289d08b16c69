//! A task: what it adds to the policy's observation, the reward terms it pays each step, and
//! the per-env state it keeps (the command, the goal), all from the robot's planar pose.

use rand_chacha::ChaCha8Rng;
use serde::{de::DeserializeOwned, Serialize};

use crate::envs::ObsLayout;

/// Where the robot is and how it moves, in the plane: what every task reads.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Pose {
    /// The trunk's position in the world frame (m).
    pub position: [f64; 2],
    /// Its yaw (rad).
    pub heading: f64,
    /// Its planar velocity in the body frame (v_x, v_y, m/s).
    pub velocity: [f64; 2],
    /// Its yaw rate ω_z (rad/s).
    pub yaw_rate: f64,
}

/// How to read a `Pose` from an env's step buffers: o^m's `lin_vel` and `ang_vel` (a legged
/// robot's, body frame), or `velocity` (a point mass's, whose body frame is the world's).
#[derive(Debug, Clone)]
pub struct PoseReader {
    velocity: usize,
    yaw_rate: Option<usize>,
}

impl PoseReader {
    pub fn new(layout: &ObsLayout) -> Result<Self, String> {
        let start = |name: &str| layout.range(name).map(|r| r.start);
        let velocity = start("lin_vel").or_else(|| start("velocity")).ok_or_else(|| {
            format!(
                "a task reads the body's velocity from o^m's `lin_vel` (or `velocity`), which this env's o^m ({}) lacks",
                layout.names().collect::<Vec<_>>().join(", ")
            )
        })?;
        Ok(Self {
            velocity,
            yaw_rate: start("ang_vel").map(|s| s + 2),
        })
    }

    /// The pose from one env's o^m row, planar position and heading.
    pub fn pose(&self, motion: &[f32], position: &[f32], heading: f32) -> Pose {
        Pose {
            position: [position[0] as f64, position[1] as f64],
            heading: heading as f64,
            velocity: [motion[self.velocity] as f64, motion[self.velocity + 1] as f64],
            yaw_rate: self.yaw_rate.map_or(0.0, |i| motion[i] as f64),
        }
    }
}

pub trait Task: Send + Sync {
    /// One env's state: its command or goal, and whatever it counts.
    type State: Clone + Serialize + DeserializeOwned + Send;

    /// How many values it appends to o^p.
    fn obs_size(&self) -> usize;
    /// Its reward terms, in the column order `step` writes them (a weight of 0 makes a term a
    /// measurement: the log's episode sums and the evaluation read it).
    fn reward_terms(&self) -> &'static [&'static str];
    /// The weight of each term, for a policy step of `dt` seconds where `scale_by_dt`.
    fn weights(&self, dt: f64, scale_by_dt: bool) -> Vec<f64>;
    /// A new episode that starts at `pose`.
    fn begin(&self, pose: &Pose, rng: &mut ChaCha8Rng) -> Self::State;
    /// One step, from `before` to `after` (the pose the action led to, before any reset): its
    /// terms into `terms`.
    fn step(&self, state: &mut Self::State, before: &Pose, after: &Pose, rng: &mut ChaCha8Rng, terms: &mut [f32]);
    /// What the policy is told at `pose`: `obs_size` values into `out`.
    fn observe(&self, state: &Self::State, pose: &Pose, out: &mut [f32]);
}

/// `v` (world frame) in the frame of a body whose yaw is `heading`.
pub fn into_heading_frame(v: [f64; 2], heading: f64) -> [f64; 2] {
    let (s, c) = heading.sin_cos();
    [c * v[0] + s * v[1], -s * v[0] + c * v[1]]
}
