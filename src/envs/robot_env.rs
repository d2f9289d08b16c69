//! One simulated robot: PD control at every physics substep, the paper's observations (Eqs. 1–2)
//! and the regularization terms of Table I. `RobotVecEnv` runs many of these in parallel.

use mujoco_rs::mujoco_c::mjtWarning;
use mujoco_rs::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::config::EnvConfig;
use super::randomization::{sample_episode, uniform, EpisodeParams, MAX_ACTION_DELAY};
use super::recording::PhysicsSample;
use super::robot::Robot;
use super::robot_model::{GeomRole, RobotModel, TRUNK_BIT};
use super::vec_env::StepRow;

/// Columns of the reward-term buffer, unweighted (paper Table I).
pub const REWARD_TERMS: [&str; 6] = [
    "lin_vel_z",
    "ang_vel_xy",
    "torque",
    "joint_acc",
    "action_rate",
    "collision",
];

/// What the environments share: the robot, its model with the addresses, and the settings.
#[derive(Debug)]
pub struct RobotContext {
    pub model: RobotModel,
    pub robot: Robot,
    pub config: EnvConfig,
    /// The scale s of the U(−s, s) sensor noise on each value of o^m as the policy sees it;
    /// empty when observation noise is off.
    pub observation_noise: Vec<f32>,
}

impl RobotContext {
    pub fn new(model: RobotModel, robot: Robot, config: EnvConfig) -> Self {
        let noise = &config.randomization.observation_noise;
        let observation_noise = match noise.enabled {
            true => noise.motion_scales(robot.num_joints()),
            false => Vec::new(),
        };
        Self {
            model,
            robot,
            config,
            observation_noise,
        }
    }

    pub fn num_joints(&self) -> usize {
        self.robot.num_joints()
    }

    /// The length of o^m: 9 + 2 n.
    pub fn motion_obs_size(&self) -> usize {
        9 + 2 * self.num_joints()
    }

    /// The length of o^p: o^m and the previous action.
    pub fn policy_obs_size(&self) -> usize {
        self.motion_obs_size() + self.num_joints()
    }
}

/// Contacts between the robot and the ground at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GroundContacts {
    /// Bit b set: penalized body b (trunk 0, thighs 1..=L, calves L+1..=2L) touches the ground.
    pub penalized_bodies: u16,
    /// Bit l set: the foot of leg l (the robot file's order) touches the ground.
    pub feet: u8,
    /// A hip touches the ground.
    pub hip: bool,
}

impl GroundContacts {
    pub fn trunk(&self) -> bool {
        self.penalized_bodies & (1 << TRUNK_BIT) != 0
    }

    /// The robot fell: its trunk or a hip is on the ground.
    pub fn fallen(&self) -> bool {
        self.trunk() || self.hip
    }

    /// n_collision of Table I.
    pub fn collisions(&self) -> u32 {
        self.penalized_bodies.count_ones()
    }

    /// The foot of leg `leg` touches the ground.
    pub fn foot(&self, leg: usize) -> bool {
        self.feet & (1 << leg) != 0
    }
}

/// The robot's state in the quantities the observations and rewards are made of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseState {
    pub position: [f64; 3],
    /// Orientation quaternion (w, x, y, z), body to world.
    pub orientation: [f64; 4],
    /// Linear velocity in the body frame.
    pub lin_vel: [f64; 3],
    /// Angular velocity in the body frame.
    pub ang_vel: [f64; 3],
    /// The unit gravity direction in the body frame.
    pub gravity: [f64; 3],
}

impl BaseState {
    /// The trunk's yaw about the world's z axis, in (−π, π].
    pub fn heading(&self) -> f64 {
        heading_of(self.orientation)
    }
}

/// The yaw about the world's z axis of a body-to-world quaternion (w, x, y, z), in (−π, π].
pub fn heading_of([w, x, y, z]: [f64; 4]) -> f64 {
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// The inputs of the regularization terms for one policy step.
pub struct RegularizationInputs<'a> {
    pub base: &'a BaseState,
    pub torque: &'a [f64],
    pub joint_vel: &'a [f64],
    pub prev_joint_vel: &'a [f64],
    pub action: &'a [f32],
    pub prev_action: &'a [f32],
    pub collisions: u32,
    pub dt: f64,
}

/// Paper Table I, unweighted, in the order of `REWARD_TERMS`.
pub fn regularization_terms(x: &RegularizationInputs) -> [f32; 6] {
    let sum_sq = |it: &mut dyn Iterator<Item = f64>| it.map(|v| v * v).sum::<f64>();
    let lin_vel_z = x.base.lin_vel[2].powi(2);
    let ang_vel_xy = x.base.ang_vel[0].powi(2) + x.base.ang_vel[1].powi(2);
    let torque = sum_sq(&mut x.torque.iter().copied());
    let joint_acc = sum_sq(&mut x.joint_vel.iter().zip(x.prev_joint_vel).map(|(v, v0)| (v - v0) / x.dt));
    let action_rate = sum_sq(&mut x.action.iter().zip(x.prev_action).map(|(a, a0)| (a - a0) as f64));
    [
        lin_vel_z,
        ang_vel_xy,
        torque,
        joint_acc,
        action_rate,
        x.collisions as f64,
    ]
    .map(|v| v as f32)
}

/// R(q)ᵀ v: a world-frame vector in the body frame of orientation q = (w, x, y, z).
pub fn rotate_into_body(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let (w, u) = (q[0], [q[1], q[2], q[3]]);
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let uv = cross(u, v);
    let uuv = cross(u, uv);
    std::array::from_fn(|i| v[i] - 2.0 * w * uv[i] + 2.0 * uuv[i])
}

/// q* = q_default + action_scale · a, per joint, into `target`.
fn write_targets(robot: &Robot, action: &[f32], target: &mut [f64]) {
    for (j, q) in target.iter_mut().enumerate() {
        *q = robot.default_joint_angles[j] + robot.action_scale * action[j] as f64;
    }
}

/// Warnings after which MuJoCo's state can no longer be trusted.
const DIVERGENCE_WARNINGS: [mjtWarning; 4] = [
    mjtWarning::mjWARN_BADQPOS,
    mjtWarning::mjWARN_BADQVEL,
    mjtWarning::mjWARN_BADQACC,
    mjtWarning::mjWARN_BADCTRL,
];

/// Everything that makes an env continue exactly where it was: MuJoCo's integration state,
/// this episode's randomized model values, and the env's own bookkeeping.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RobotEnvSnapshot {
    physics: Vec<f64>,
    geom_friction: Vec<[f64; 3]>,
    geom_solref: Vec<[f64; 2]>,
    body_mass: Vec<f64>,
    body_inertia: Vec<[f64; 3]>,
    dof_damping: Vec<f64>,
    dof_frictionloss: Vec<f64>,
    dof_armature: Vec<f64>,
    rng: ChaCha8Rng,
    episode: EpisodeParams,
    action_queue: Vec<f32>,
    queue_head: usize,
    prev_joint_vel: Vec<f64>,
    last_torque: Vec<f64>,
    steps: usize,
    divergences: u64,
}

/// MuJoCo's full integration state (qpos, qvel, act, warm start, controls, applied forces, time).
const PHYSICS_STATE: u32 = mujoco_rs::mujoco_c::mjtState::mjSTATE_INTEGRATION as u32;

pub struct RobotEnv {
    data: MjData<Box<MjModel>>,
    rng: ChaCha8Rng,
    episode: EpisodeParams,
    /// The last MAX_ACTION_DELAY + 1 actions, one row of n joints each, newest at `queue_head`:
    /// that one is a_{t−1} of o^p.
    action_queue: Vec<f32>,
    queue_head: usize,
    prev_joint_vel: Vec<f64>,
    last_torque: Vec<f64>,
    /// This policy step's PD targets q*, and the joints' state at the current physics step.
    target: Vec<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    saturated: Vec<bool>,
    steps: usize,
    divergence_warnings: i32,
    divergences: u64,
    /// Every physics step since the last `take_physics_samples`, while recording is on.
    physics_samples: Option<Vec<PhysicsSample>>,
}

impl RobotEnv {
    /// Env `index` of a run seeded with `seed`: its own random stream, whatever the thread count.
    pub fn new(ctx: &RobotContext, seed: u64, index: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(index);
        let data = MjData::new(Box::new(ctx.model.model.clone()));
        let n = ctx.num_joints();
        let mut env = Self {
            data,
            rng,
            episode: EpisodeParams::nominal(n),
            action_queue: vec![0.0; (MAX_ACTION_DELAY + 1) * n],
            queue_head: 0,
            prev_joint_vel: vec![0.0; n],
            last_torque: vec![0.0; n],
            target: vec![0.0; n],
            q: vec![0.0; n],
            qd: vec![0.0; n],
            saturated: vec![false; n],
            steps: 0,
            divergence_warnings: 0,
            divergences: 0,
            physics_samples: None,
        };
        env.reset(ctx);
        env
    }

    pub fn snapshot(&self) -> RobotEnvSnapshot {
        let model = self.data.model();
        RobotEnvSnapshot {
            physics: self.data.state(PHYSICS_STATE).into_vec(),
            geom_friction: model.geom_friction().to_vec(),
            geom_solref: model.geom_solref().to_vec(),
            body_mass: model.body_mass().to_vec(),
            body_inertia: model.body_inertia().to_vec(),
            dof_damping: model.dof_damping().to_vec(),
            dof_frictionloss: model.dof_frictionloss().to_vec(),
            dof_armature: model.dof_armature().to_vec(),
            rng: self.rng.clone(),
            episode: self.episode.clone(),
            action_queue: self.action_queue.clone(),
            queue_head: self.queue_head,
            prev_joint_vel: self.prev_joint_vel.clone(),
            last_torque: self.last_torque.clone(),
            steps: self.steps,
            divergences: self.divergences,
        }
    }

    /// Puts the env back into the state `snapshot` was taken in (from an env of the same model).
    pub fn restore(&mut self, snapshot: &RobotEnvSnapshot) -> Result<(), String> {
        {
            // SAFETY: only values of existing entries change, from a snapshot of the same model.
            let model = unsafe { self.data.model_mut() };
            let sizes = (model.geom_friction().len(), model.body_mass().len());
            if sizes != (snapshot.geom_friction.len(), snapshot.body_mass.len())
                || snapshot.geom_solref.len() != sizes.0
                || snapshot.body_inertia.len() != sizes.1
                || [
                    &snapshot.dof_damping,
                    &snapshot.dof_frictionloss,
                    &snapshot.dof_armature,
                ]
                .iter()
                .any(|dofs| dofs.len() != model.dof_damping().len())
                || snapshot.action_queue.len() != self.action_queue.len()
                || snapshot.prev_joint_vel.len() != self.prev_joint_vel.len()
                || snapshot.last_torque.len() != self.last_torque.len()
                || snapshot.episode.motor_strength.len() != self.episode.motor_strength.len()
            {
                return Err("the snapshot comes from a different model".into());
            }
            model.geom_friction_mut().copy_from_slice(&snapshot.geom_friction);
            model.geom_solref_mut().copy_from_slice(&snapshot.geom_solref);
            model.body_mass_mut().copy_from_slice(&snapshot.body_mass);
            model.body_inertia_mut().copy_from_slice(&snapshot.body_inertia);
            model.dof_damping_mut().copy_from_slice(&snapshot.dof_damping);
            model.dof_frictionloss_mut().copy_from_slice(&snapshot.dof_frictionloss);
            model.dof_armature_mut().copy_from_slice(&snapshot.dof_armature);
        }
        self.data
            .set_state(&snapshot.physics, PHYSICS_STATE)
            .map_err(|e| format!("MuJoCo state: {e}"))?;
        self.data.forward();
        self.rng = snapshot.rng.clone();
        self.episode = snapshot.episode.clone();
        self.action_queue.copy_from_slice(&snapshot.action_queue);
        self.queue_head = snapshot.queue_head;
        self.prev_joint_vel.copy_from_slice(&snapshot.prev_joint_vel);
        self.last_torque.copy_from_slice(&snapshot.last_torque);
        self.steps = snapshot.steps;
        self.divergences = snapshot.divergences;
        // MuJoCo's warning counters are not state: count from where this data's stand.
        self.divergence_warnings = self.divergence_warning_count();
        Ok(())
    }

    /// Starts (or stops) keeping a `PhysicsSample` of every physics step, for the audit.
    pub fn record_physics(&mut self, on: bool) {
        self.physics_samples = on.then(Vec::new);
    }

    /// The physics steps recorded since the last call (empty when recording is off).
    pub fn take_physics_samples(&mut self) -> Vec<PhysicsSample> {
        self.physics_samples.as_mut().map(std::mem::take).unwrap_or_default()
    }

    pub fn data(&self) -> &MjData<Box<MjModel>> {
        &self.data
    }

    pub fn divergences(&self) -> u64 {
        self.divergences
    }

    pub fn episode_params(&self) -> &EpisodeParams {
        &self.episode
    }

    /// Starts a new episode: randomization draws, then the nominal pose with reset noise.
    pub fn reset(&mut self, ctx: &RobotContext) {
        let (robot_model, config) = (&ctx.model, &ctx.config);
        self.data.reset();
        // SAFETY: randomization writes values of existing model entries; no size changes.
        let model = unsafe { self.data.model_mut() };
        self.episode = sample_episode(&config.randomization, robot_model, model, &mut self.rng);
        if config.randomization.changes_model() {
            // Masses changed: recompute the derived constants (subtree masses, inverse weights).
            self.data.set_const();
        }

        let reset = &config.reset;
        let rng = &mut self.rng;
        let qpos = self.data.qpos_mut();
        let base = robot_model.free_qpos_adr;
        qpos[base..base + 7].copy_from_slice(&[0.0, 0.0, ctx.robot.start_height, 1.0, 0.0, 0.0, 0.0]);
        for j in 0..ctx.num_joints() {
            let noise = uniform(rng, -reset.joint_angle_noise, reset.joint_angle_noise);
            let [lo, hi] = robot_model.joint_range[j];
            qpos[robot_model.joint_qpos_adr[j]] = (ctx.robot.default_joint_angles[j] + noise).clamp(lo, hi);
        }
        let qvel = self.data.qvel_mut();
        let base = robot_model.free_dof_adr;
        for i in 0..6 {
            let n = if i < 3 {
                reset.base_lin_vel_noise
            } else {
                reset.base_ang_vel_noise
            };
            qvel[base + i] = uniform(rng, -n, n);
        }
        self.data.forward();

        self.action_queue.fill(0.0);
        let qvel = self.data.qvel();
        for (v, &i) in self.prev_joint_vel.iter_mut().zip(&robot_model.joint_dof_adr) {
            *v = qvel[i];
        }
        self.last_torque.fill(0.0);
        self.steps = 0;
        self.divergence_warnings = self.divergence_warning_count();
    }

    /// Overwrites the base's pose and velocity (world-frame linear, body-frame angular
    /// velocity, as MuJoCo's free joint stores them) and recomputes the derived quantities.
    pub fn set_base(
        &mut self,
        robot: &RobotModel,
        position: [f64; 3],
        orientation: [f64; 4],
        lin_vel_world: [f64; 3],
        ang_vel_body: [f64; 3],
    ) {
        let (p, v) = (robot.free_qpos_adr, robot.free_dof_adr);
        self.data.qpos_mut()[p..p + 3].copy_from_slice(&position);
        self.data.qpos_mut()[p + 3..p + 7].copy_from_slice(&orientation);
        self.data.qvel_mut()[v..v + 3].copy_from_slice(&lin_vel_world);
        self.data.qvel_mut()[v + 3..v + 6].copy_from_slice(&ang_vel_body);
        self.data.forward();
    }

    pub fn base_state(&self, robot: &RobotModel) -> BaseState {
        let (qpos, qvel) = (self.data.qpos(), self.data.qvel());
        let (p, v) = (robot.free_qpos_adr, robot.free_dof_adr);
        let position = [qpos[p], qpos[p + 1], qpos[p + 2]];
        let orientation = [qpos[p + 3], qpos[p + 4], qpos[p + 5], qpos[p + 6]];
        BaseState {
            position,
            orientation,
            lin_vel: rotate_into_body(orientation, [qvel[v], qvel[v + 1], qvel[v + 2]]),
            ang_vel: [qvel[v + 3], qvel[v + 4], qvel[v + 5]],
            gravity: rotate_into_body(orientation, [0.0, 0.0, -1.0]),
        }
    }

    /// MuJoCo's generalized positions: the free joint (x, y, z, quaternion w x y z), then the
    /// leg joints in the model's order.
    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }

    /// Joint angles in policy order.
    pub fn joint_pos(&self, robot: &RobotModel) -> Vec<f64> {
        robot.joint_qpos_adr.iter().map(|&i| self.data.qpos()[i]).collect()
    }

    /// Joint speeds in policy order.
    pub fn joint_vel(&self, robot: &RobotModel) -> Vec<f64> {
        robot.joint_dof_adr.iter().map(|&i| self.data.qvel()[i]).collect()
    }

    /// The joints' angles and speeds into `self.q` and `self.qd`.
    fn read_joints(&mut self, robot: &RobotModel) {
        let (qpos, qvel) = (self.data.qpos(), self.data.qvel());
        for j in 0..self.q.len() {
            self.q[j] = qpos[robot.joint_qpos_adr[j]];
            self.qd[j] = qvel[robot.joint_dof_adr[j]];
        }
    }

    /// The action row `slot` of the queue.
    fn queued(&self, slot: usize) -> &[f32] {
        let n = self.q.len();
        &self.action_queue[slot * n..(slot + 1) * n]
    }

    fn queue_len(&self) -> usize {
        MAX_ACTION_DELAY + 1
    }

    pub fn ground_contacts(&self, robot: &RobotModel) -> GroundContacts {
        let mut contacts = GroundContacts::default();
        for c in self.data.contact() {
            let roles = [robot.geom_role[c.geom1 as usize], robot.geom_role[c.geom2 as usize]];
            let robot = match roles {
                [GeomRole::Ground, other] | [other, GeomRole::Ground] => other,
                _ => continue,
            };
            match robot {
                GeomRole::Penalized { body_bit } => contacts.penalized_bodies |= 1 << body_bit,
                GeomRole::Foot { leg } => contacts.feet |= 1 << leg,
                GeomRole::Hip => contacts.hip = true,
                GeomRole::Ground | GeomRole::Other => {}
            }
        }
        contacts
    }

    /// o^m (Eq. 1) into `out` (9 + 2 n values): v, ω, g (body frame), θ − θ_default, θ̇.
    pub fn write_motion_obs(&self, ctx: &RobotContext, out: &mut [f32]) {
        let base = self.base_state(&ctx.model);
        let (qpos, qvel) = (self.data.qpos(), self.data.qvel());
        let values = base.lin_vel.iter().chain(&base.ang_vel).chain(&base.gravity).copied();
        let joints = ctx
            .model
            .joint_qpos_adr
            .iter()
            .zip(&ctx.robot.default_joint_angles)
            .map(|(&i, q0)| qpos[i] - q0);
        let speeds = ctx.model.joint_dof_adr.iter().map(|&i| qvel[i]);
        for (o, v) in out.iter_mut().zip(values.chain(joints).chain(speeds)) {
            *o = v as f32;
        }
    }

    /// o^p (Eq. 2): o^m as the sensors give it (with this step's noise, where it is on)
    /// followed by the previous action.
    fn write_policy_obs(&mut self, ctx: &RobotContext, motion: &[f32], out: &mut [f32]) {
        self.write_noise_free_policy_obs(motion, out);
        for (o, &scale) in out.iter_mut().zip(&ctx.observation_noise) {
            *o += scale * (2.0 * self.rng.random::<f32>() - 1.0);
        }
    }

    fn write_noise_free_policy_obs(&self, motion: &[f32], out: &mut [f32]) {
        out[..motion.len()].copy_from_slice(motion);
        out[motion.len()..].copy_from_slice(self.queued(self.queue_head));
    }

    fn write_reset_obs(&mut self, ctx: &RobotContext, row: &mut StepRow) {
        self.write_motion_obs(ctx, row.obs_motion);
        self.write_policy_obs(ctx, row.obs_motion, row.obs_policy);
        self.write_planar_position(&ctx.model, row.planar_position);
        *row.heading = self.base_state(&ctx.model).heading() as f32;
    }

    /// The trunk's planar position (x, y) in the world frame into `out`.
    pub fn write_planar_position(&self, robot: &RobotModel, out: &mut [f32]) {
        let p = robot.free_qpos_adr;
        out[0] = self.data.qpos()[p] as f32;
        out[1] = self.data.qpos()[p + 1] as f32;
    }

    /// Writes the first observation of the current episode into the `obs_*` rows.
    pub fn observe(&mut self, ctx: &RobotContext, obs_policy: &mut [f32], obs_motion: &mut [f32]) {
        self.write_motion_obs(ctx, obs_motion);
        self.write_policy_obs(ctx, obs_motion, obs_policy);
    }

    /// The current observation without sensor noise, drawing nothing from the env's random
    /// stream: after a restore, which must leave that stream where the snapshot had it.
    pub fn observe_noise_free(&self, ctx: &RobotContext, obs_policy: &mut [f32], obs_motion: &mut [f32]) {
        self.write_motion_obs(ctx, obs_motion);
        self.write_noise_free_policy_obs(obs_motion, obs_policy);
    }

    fn divergence_warning_count(&self) -> i32 {
        let warnings = self.data.warning();
        DIVERGENCE_WARNINGS.iter().map(|&w| warnings[w as usize].number).sum()
    }

    fn state_is_finite(&self) -> bool {
        self.data.qpos().iter().chain(self.data.qvel()).all(|v| v.is_finite())
    }

    /// One policy step: `decimation` physics steps under the PD law, then observations,
    /// reward terms, termination, and the automatic reset of a finished episode.
    pub fn step(&mut self, ctx: &RobotContext, action: &[f32], mut row: StepRow) {
        let (robot_model, config) = (&ctx.model, &ctx.config);
        if !action.iter().all(|a| a.is_finite()) {
            return self.recover_from_divergence(ctx, &mut row);
        }
        let (n, slots) = (ctx.num_joints(), self.queue_len());
        let clip = config.action_clip as f32;
        self.queue_head = (self.queue_head + 1) % slots;
        let newest = &mut self.action_queue[self.queue_head * n..(self.queue_head + 1) * n];
        for (slot, a) in newest.iter_mut().zip(action) {
            *slot = a.clamp(-clip, clip);
        }
        let delayed = (self.queue_head + slots - self.episode.action_delay) % slots;
        self.set_targets(ctx, delayed);
        self.run_physics(ctx);
        self.steps += 1;
        self.push_if_due(ctx);

        if !self.state_is_finite() || self.divergence_warning_count() != self.divergence_warnings {
            return self.recover_from_divergence(ctx, &mut row);
        }

        self.write_motion_obs(ctx, row.final_obs_motion);
        self.write_policy_obs(ctx, row.final_obs_motion, row.final_obs_policy);
        self.write_planar_position(robot_model, row.final_planar_position);
        let base = self.base_state(robot_model);
        *row.final_heading = base.heading() as f32;
        self.read_joints(robot_model);
        let contacts = self.ground_contacts(robot_model);
        let terms = regularization_terms(&RegularizationInputs {
            base: &base,
            torque: &self.last_torque,
            joint_vel: &self.qd,
            prev_joint_vel: &self.prev_joint_vel,
            action: self.queued(self.queue_head),
            prev_action: self.queued((self.queue_head + slots - 1) % slots),
            collisions: contacts.collisions(),
            dt: config.policy_dt(),
        });
        row.reward_terms.copy_from_slice(&terms);
        self.prev_joint_vel.copy_from_slice(&self.qd);

        *row.terminated = contacts.fallen();
        *row.truncated = !*row.terminated && self.steps >= config.max_episode_steps();
        *row.diverged = false;
        if *row.terminated || *row.truncated {
            self.reset(ctx);
            self.write_reset_obs(ctx, &mut row);
        } else {
            row.obs_motion.copy_from_slice(row.final_obs_motion);
            row.obs_policy.copy_from_slice(row.final_obs_policy);
            row.planar_position.copy_from_slice(row.final_planar_position);
            *row.heading = base.heading() as f32;
        }
    }

    /// The physics of one policy step: `decimation` MuJoCo steps, each under the PD law toward
    /// q* = q_default + action_scale · a behind the motor model. This alone is what
    /// `bench physics` calls the floor.
    pub fn simulate(&mut self, ctx: &RobotContext, action: &[f32]) {
        write_targets(&ctx.robot, action, &mut self.target);
        self.run_physics(ctx);
    }

    /// The PD targets of the queued action `slot`.
    fn set_targets(&mut self, ctx: &RobotContext, slot: usize) {
        let n = self.target.len();
        write_targets(
            &ctx.robot,
            &self.action_queue[slot * n..(slot + 1) * n],
            &mut self.target,
        );
    }

    /// `decimation` MuJoCo steps under the PD law toward `self.target`.
    fn run_physics(&mut self, ctx: &RobotContext) {
        let (robot_model, robot) = (&ctx.model, &ctx.robot);
        let (kp, kd) = (robot.kp * self.episode.kp_factor, robot.kd * self.episode.kd_factor);
        for _ in 0..ctx.config.decimation {
            self.read_joints(robot_model);
            let ctrl = self.data.ctrl_mut();
            for j in 0..self.target.len() {
                // τ = Kp (q* − q) − Kd q̇, then what the motor can give at q̇.
                let tau_pd = kp * (self.target[j] - self.q[j]) - kd * self.qd[j];
                let out = robot.motors[j].apply(tau_pd, self.qd[j], self.episode.motor_strength[j]);
                ctrl[robot_model.joint_ctrl_adr[j]] = out.torque;
                self.last_torque[j] = out.torque;
                self.saturated[j] = out.saturated;
            }
            self.data.step();
            if self.physics_samples.is_some() {
                let sample = PhysicsSample {
                    joint_vel: self.qd.clone(),
                    torque: self.last_torque.clone(),
                    saturated: self.saturated.clone(),
                    feet: self.ground_contacts(robot_model).feet,
                };
                if let Some(samples) = &mut self.physics_samples {
                    samples.push(sample);
                }
            }
        }
    }

    /// Random pushes (legged_gym): every interval, the base's horizontal velocity is redrawn.
    fn push_if_due(&mut self, ctx: &RobotContext) {
        let push = &ctx.config.randomization.push;
        let interval = (push.interval_s / ctx.config.policy_dt()).round().max(1.0) as usize;
        if push.enabled && self.steps.is_multiple_of(interval) {
            let v = ctx.model.free_dof_adr;
            for axis in 0..2 {
                self.data.qvel_mut()[v + axis] = uniform(&mut self.rng, -push.max_velocity, push.max_velocity);
            }
        }
    }

    /// A non-finite state or action: reset, report a terminated and diverged step with zero
    /// rewards, and give the new episode's observation as both the final and the next one.
    fn recover_from_divergence(&mut self, ctx: &RobotContext, row: &mut StepRow) {
        self.divergences += 1;
        self.reset(ctx);
        self.write_reset_obs(ctx, row);
        row.final_planar_position.copy_from_slice(row.planar_position);
        *row.final_heading = *row.heading;
        row.final_obs_motion.copy_from_slice(row.obs_motion);
        row.final_obs_policy.copy_from_slice(row.obs_policy);
        row.reward_terms.fill(0.0);
        *row.terminated = true;
        *row.truncated = false;
        *row.diverged = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_into_body_frame_matches_a_hand_example() {
        // Yaw of +90° about z: the world x axis is the body's −y axis.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let v = rotate_into_body([h, 0.0, 0.0, h], [1.0, 0.0, 0.0]);
        assert!(
            (v[0]).abs() < 1e-12 && (v[1] + 1.0).abs() < 1e-12 && v[2].abs() < 1e-12,
            "{v:?}"
        );
        // Roll of 180° about x: gravity points up in the body frame.
        let g = rotate_into_body([0.0, 1.0, 0.0, 0.0], [0.0, 0.0, -1.0]);
        assert!((g[2] - 1.0).abs() < 1e-12, "{g:?}");
    }

    #[test]
    fn regularization_terms_match_a_hand_computation() {
        let base = BaseState {
            position: [0.0; 3],
            orientation: [1.0, 0.0, 0.0, 0.0],
            lin_vel: [0.3, -0.2, 0.5],
            ang_vel: [1.0, -2.0, 3.0],
            gravity: [0.0, 0.0, -1.0],
        };
        let mut torque = [0.0; 12];
        torque[0] = 3.0;
        torque[5] = -4.0;
        let mut joint_vel = [0.0; 12];
        joint_vel[1] = 0.2;
        let prev_joint_vel = [0.1; 12];
        let mut action = [0.0f32; 12];
        action[2] = 1.0;
        let mut prev_action = [0.0f32; 12];
        prev_action[2] = -0.5;
        prev_action[3] = 0.5;
        let terms = regularization_terms(&RegularizationInputs {
            base: &base,
            torque: &torque,
            joint_vel: &joint_vel,
            prev_joint_vel: &prev_joint_vel,
            action: &action,
            prev_action: &prev_action,
            collisions: 2,
            dt: 0.02,
        });
        // v_z² = 0.25; ω_x² + ω_y² = 1 + 4; Σ τ² = 9 + 16;
        // Σ q̈²: one joint (0.2 − 0.1)/0.02 = 5, eleven joints (0 − 0.1)/0.02 = −5 → 12 · 25 = 300;
        // Σ Δa²: 1.5² + 0.5² = 2.5; collisions 2.
        let expected = [0.25, 5.0, 25.0, 300.0, 2.5, 2.0];
        for (got, want) in terms.iter().zip(expected) {
            assert!((got - want).abs() < 1e-4 * want.max(1.0), "{terms:?} vs {expected:?}");
        }
    }
}
