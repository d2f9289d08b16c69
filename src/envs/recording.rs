//! What an env keeps of an episode for drawing and auditing it: the simulator's state at every
//! step of the robot, and every physics step as the motors and the feet saw it.

/// One physics step as the motors and the feet saw it: what the physics audit is made of.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PhysicsSample {
    /// q̇ at which the motors computed their torque (rad/s), per joint.
    pub joint_vel: Vec<f64>,
    /// The torque applied (N·m).
    pub torque: Vec<f64>,
    /// The PD law asked for more than the motor had at that speed.
    pub saturated: Vec<bool>,
    /// Ground contact of each foot after the step (bit l: leg l).
    pub feet: u8,
}

/// One env's recording (`VecEnv::record_states`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recording {
    /// MuJoCo's qpos at the start of every step of the robot (after a reset: the new episode's).
    pub states: Vec<Vec<f64>>,
    /// Every physics step since recording began.
    pub physics: Vec<PhysicsSample>,
    /// Physics steps per step of the robot.
    pub physics_per_step: usize,
}

impl Recording {
    /// Only the first `steps` steps of the robot: what belongs to the episode that lasted them.
    pub fn truncate(&mut self, steps: usize) {
        self.states.truncate(steps);
        self.physics.truncate(steps * self.physics_per_step);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncating_keeps_the_physics_steps_of_the_kept_steps() {
        let sample = |feet| PhysicsSample {
            feet,
            ..Default::default()
        };
        let mut recording = Recording {
            states: vec![vec![0.0]; 5],
            physics: (0..8).map(sample).collect(),
            physics_per_step: 2,
        };
        recording.truncate(3);
        assert_eq!(recording.states.len(), 3);
        assert_eq!(recording.physics.len(), 6);
        assert_eq!(recording.physics[5].feet, 5);
    }
}
