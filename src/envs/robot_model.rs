//! A robot's MuJoCo model: its MJCF (built in or a user's), and the indices the env needs,
//! resolved once by the names the robot file gives, so that any MJCF with those names works.

use mujoco_rs::mujoco_c::{mjtBias, mjtCone, mjtGain, mjtJoint, mjtTrn};
use mujoco_rs::prelude::*;
use std::sync::Once;

use super::config::{EnvConfig, FrictionCone};
use super::robot::{Mjcf, Robot};

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("MuJoCo could not load {origin}: {message}")]
    Load { origin: String, message: String },
    #[error("{origin}: {what}")]
    Structure { origin: String, what: String },
}

/// What a geom is, for contacts with the ground.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GeomRole {
    /// Part of the world body (the floor, terrain).
    Ground,
    /// The foot of leg `leg` (in the robot file's order). Foot contacts are the gait, not
    /// collisions.
    Foot { leg: u8 },
    /// A trunk (bit 0), thigh (bits 1..=L) or calf (bits L+1..=2L) geom of L legs: touching the
    /// ground counts as a collision of that body; bit 0 also ends the episode.
    Penalized { body_bit: u8 },
    /// A hip geom. A robot on its side rests on its hip cylinders with the trunk in the air: a hip
    /// on the ground ends the episode as a trunk contact does (Table I's collision count stays
    /// trunk/thigh/calf).
    Hip,
    /// Anything else (visual geoms, other bodies).
    Other,
}

/// The trunk's bit in the collision mask.
pub const TRUNK_BIT: u8 = 0;

/// A compiled robot model and the addresses into it, one entry per joint in policy order.
#[derive(Debug)]
pub struct RobotModel {
    pub model: MjModel,
    /// Where it came from, for messages.
    pub origin: String,
    pub trunk_body: usize,
    pub free_qpos_adr: usize,
    pub free_dof_adr: usize,
    pub joint_qpos_adr: Vec<usize>,
    pub joint_dof_adr: Vec<usize>,
    /// Index into ctrl of the motor driving each joint.
    pub joint_ctrl_adr: Vec<usize>,
    pub joint_range: Vec<[f64; 2]>,
    pub geom_role: Vec<GeomRole>,
    /// Bodies of the legs (hips, thighs, calves): what `link_mass_scale` scales.
    pub leg_bodies: Vec<usize>,
}

impl RobotModel {
    /// The robot's MJCF (built in or a file), compiled with its timestep set to `sim_dt`.
    pub fn load(robot: &Robot, sim_dt: f64) -> Result<Self, ModelError> {
        route_mujoco_messages();
        let (model, origin) = match &robot.mjcf {
            Mjcf::BuiltIn { name, xml } => (MjModel::from_xml_string(xml), format!("the built-in {name} model")),
            Mjcf::File(p) => (MjModel::from_xml(p), format!("model file {}", p.display())),
        };
        let mut model = model.map_err(|e| ModelError::Load {
            origin: origin.clone(),
            message: e.to_string(),
        })?;
        model.opt_mut().timestep = sim_dt;
        Self::resolve(model, origin, robot)
    }

    /// The model of `robot` with the config's physics written into it: the timestep, the
    /// passive joint damping and friction of `[env.motor]`, the contact settings of
    /// `[env.contact]` (each only where the config sets it; otherwise the model file's own).
    pub fn for_config(robot: &Robot, config: &EnvConfig) -> Result<Self, ModelError> {
        let mut loaded = Self::load(robot, config.sim_dt)?;
        let dofs = loaded.joint_dof_adr.clone();
        if let Some(damping) = config.motor.joint_damping {
            dofs.iter().for_each(|&d| loaded.model.dof_damping_mut()[d] = damping);
        }
        if let Some(friction) = config.motor.joint_frictionloss {
            dofs.iter()
                .for_each(|&d| loaded.model.dof_frictionloss_mut()[d] = friction);
        }
        let opt = loaded.model.opt_mut();
        if let Some(cone) = config.contact.cone {
            opt.cone = match cone {
                FrictionCone::Pyramidal => mjtCone::mjCONE_PYRAMIDAL,
                FrictionCone::Elliptic => mjtCone::mjCONE_ELLIPTIC,
            } as i32;
        }
        if let Some(impratio) = config.contact.impratio {
            opt.impratio = impratio;
        }
        Ok(loaded)
    }

    fn resolve(mut model: MjModel, origin: String, robot: &Robot) -> Result<Self, ModelError> {
        let structure = |what: String| ModelError::Structure {
            origin: format!("{origin} (named by {})", robot.origin),
            what,
        };
        let body = |model: &MjModel, name: &str| {
            model
                .name_to_id(MjtObjBase::mjOBJ_BODY, name)
                .ok_or_else(|| structure(format!("has no body named `{name}`")))
        };

        let trunk_body = body(&model, &robot.trunk)?;
        let free_joint = (0..model.njnt() as usize)
            .find(|&j| model.jnt_type()[j] == mjtJoint::mjJNT_FREE && model.jnt_bodyid()[j] as usize == trunk_body)
            .ok_or_else(|| structure(format!("the body `{}` has no free joint", robot.trunk)))?;
        let free_qpos_adr = model.jnt_qposadr()[free_joint] as usize;
        let free_dof_adr = model.jnt_dofadr()[free_joint] as usize;

        let mut joint_ids = Vec::with_capacity(robot.joints.len());
        for name in &robot.joints {
            let id = model
                .name_to_id(MjtObjBase::mjOBJ_JOINT, name)
                .ok_or_else(|| structure(format!("has no joint named `{name}`")))?;
            if model.jnt_type()[id] != mjtJoint::mjJNT_HINGE {
                return Err(structure(format!("joint `{name}` is not a hinge")));
            }
            joint_ids.push(id);
        }
        let joint_qpos_adr = joint_ids.iter().map(|&j| model.jnt_qposadr()[j] as usize).collect();
        let joint_dof_adr = joint_ids.iter().map(|&j| model.jnt_dofadr()[j] as usize).collect();
        let joint_range = joint_ids.iter().map(|&j| model.jnt_range()[j]).collect();

        let mut joint_ctrl_adr = vec![usize::MAX; joint_ids.len()];
        for a in 0..model.nu() as usize {
            if model.actuator_trntype()[a] != mjtTrn::mjTRN_JOINT {
                continue;
            }
            let target = model.actuator_trnid()[a][0] as usize;
            if let Some(i) = joint_ids.iter().position(|&j| j == target) {
                joint_ctrl_adr[i] = a;
            }
        }
        if let Some(i) = joint_ctrl_adr.iter().position(|&a| a == usize::MAX) {
            return Err(structure(format!("no actuator drives joint `{}`", robot.joints[i])));
        }
        Self::make_torque_motors(&mut model, &joint_ctrl_adr);

        let bodies = |pick: fn(&super::robot::Leg) -> &str| -> Result<Vec<usize>, ModelError> {
            robot.legs.iter().map(|leg| body(&model, pick(leg))).collect()
        };
        let (hips, thighs, calves) = (bodies(|l| &l.hip)?, bodies(|l| &l.thigh)?, bodies(|l| &l.calf)?);
        let legs = robot.legs.len() as u8;
        let body_bit = |b: usize| -> Option<u8> {
            if b == trunk_body {
                return Some(TRUNK_BIT);
            }
            let leg = |set: &[usize], offset: u8| set.iter().position(|&x| x == b).map(|i| offset + i as u8);
            leg(&thighs, 1).or_else(|| leg(&calves, 1 + legs))
        };
        let mut foot_geoms = Vec::with_capacity(robot.legs.len());
        for leg in &robot.legs {
            foot_geoms.push(match &leg.foot {
                Some(name) => {
                    Some(model.name_to_id(MjtObjBase::mjOBJ_GEOM, name).ok_or_else(|| {
                        structure(format!("has no geom named `{name}` (the foot of leg {})", leg.name))
                    })?)
                }
                None => None,
            });
        }
        let is_sphere = |g: usize| model.geom_type()[g] == MjtGeomBase::mjGEOM_SPHERE;
        let foot_of = |g: usize, b: usize| -> Option<usize> {
            (0..robot.legs.len()).find(|&leg| match foot_geoms[leg] {
                Some(foot) => foot == g,
                None => calves[leg] == b && is_sphere(g),
            })
        };
        let geom_role = (0..model.ngeom() as usize)
            .map(|g| {
                let b = model.geom_bodyid()[g] as usize;
                if b == 0 {
                    GeomRole::Ground
                } else if let Some(leg) = foot_of(g, b) {
                    GeomRole::Foot { leg: leg as u8 }
                } else if hips.contains(&b) {
                    GeomRole::Hip
                } else {
                    body_bit(b).map_or(GeomRole::Other, |body_bit| GeomRole::Penalized { body_bit })
                }
            })
            .collect();

        let leg_bodies = (0..model.nbody() as usize)
            .filter(|&b| b != 0 && b != trunk_body && model.body_rootid()[b] as usize == trunk_body)
            .collect();

        Ok(Self {
            model,
            origin,
            trunk_body,
            free_qpos_adr,
            free_dof_adr,
            joint_qpos_adr,
            joint_dof_adr,
            joint_ctrl_adr,
            joint_range,
            geom_role,
            leg_bodies,
        })
    }

    /// modskill runs its own PD controller, so every actuator of the robot's joints becomes a
    /// plain torque motor (gain 1, no bias, gear 1, unclipped): a position-servo model such as
    /// Menagerie's A1 or Go2 works unchanged.
    fn make_torque_motors(model: &mut MjModel, ctrl_adr: &[usize]) {
        // SAFETY: only values of existing entries change; no size, index or address does.
        let m = unsafe { model.ffi_mut() };
        for &a in ctrl_adr {
            // SAFETY: `a < nu`, and each array holds nu rows of the documented width.
            unsafe {
                *m.actuator_gaintype.add(a) = mjtGain::mjGAIN_FIXED as i32;
                *m.actuator_biastype.add(a) = mjtBias::mjBIAS_NONE as i32;
                let gain = std::slice::from_raw_parts_mut(m.actuator_gainprm.add(a * 10), 10);
                gain.fill(0.0);
                gain[0] = 1.0;
                std::slice::from_raw_parts_mut(m.actuator_biasprm.add(a * 10), 10).fill(0.0);
                let gear = std::slice::from_raw_parts_mut(m.actuator_gear.add(a * 6), 6);
                gear.fill(0.0);
                gear[0] = 1.0;
                *m.actuator_ctrllimited.add(a) = false;
                *m.actuator_forcelimited.add(a) = false;
            }
        }
    }

    /// The robot's total mass (kg).
    pub fn total_mass(&self) -> f64 {
        self.model.body_mass().iter().sum()
    }
}

/// MuJoCo's warnings (an unstable simulation, say) are what each env's divergence guard
/// catches and counts; written to MUJOCO_LOG.TXT in the working directory they would only be
/// noise, and its info messages (compile times) too. Errors go to stderr.
fn route_mujoco_messages() {
    static ROUTED: Once = Once::new();
    fn handle(message: &MjLogMessage) {
        if message.level() == MjtLogLevel::mjLOG_ERROR {
            eprintln!("MuJoCo: {}", message.subject());
        }
    }
    // SAFETY: this runs before the first model of the process is loaded, so before any
    // thread steps a simulation (every env is built from a loaded model).
    ROUTED.call_once(|| unsafe { set_log_handler(handle) });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot(name: &str) -> Robot {
        EnvConfig::for_robot(name).unwrap().robot().unwrap()
    }

    fn feet(model: &RobotModel) -> Vec<u8> {
        model
            .geom_role
            .iter()
            .filter_map(|r| match r {
                GeomRole::Foot { leg } => Some(*leg),
                _ => None,
            })
            .collect()
    }

    fn penalized(model: &RobotModel) -> std::collections::BTreeSet<u8> {
        model
            .geom_role
            .iter()
            .filter_map(|r| match r {
                GeomRole::Penalized { body_bit } => Some(*body_bit),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn built_in_a1_has_the_spec_figures() {
        let a1 = RobotModel::load(&robot("a1"), 0.005).unwrap();
        let m = &a1.model;
        assert!((a1.total_mass() - 12.45).abs() < 0.02, "total mass {}", a1.total_mass());
        assert_eq!(m.nu(), 12);
        assert_eq!(m.nq(), 19);
        assert!((m.opt().timestep - 0.005).abs() < 1e-12);
        assert_eq!(a1.joint_range[2], [-2.69653, -0.916298]);
        assert_eq!(feet(&a1), vec![0, 1, 2, 3]);
        assert_eq!(a1.leg_bodies.len(), 12);
        assert_eq!(penalized(&a1), (0..9).collect());
    }

    #[test]
    #[allow(clippy::approx_constant)] // the MJCF's joint ranges, compared as written
    fn built_in_go2_has_its_spec_figures() {
        let go2 = RobotModel::load(&robot("go2"), 0.005).unwrap();
        // robots/go2-spec.md: 6.921 + 4 × (0.678 + 1.152 + 0.241352) kg.
        assert!(
            (go2.total_mass() - 15.206408).abs() < 1e-6,
            "total mass {}",
            go2.total_mass()
        );
        assert_eq!((go2.model.nu(), go2.model.nq()), (12, 19));
        // Policy order FR, FL, RR, RL × hip, thigh, calf: FR calf, RR thigh (a rear hip). The
        // figures are the MJCF's as written (−0.5236 is not π/6 there, but Unitree's rounding).
        assert_eq!(go2.joint_range[2], [-2.7227, -0.83776]);
        assert_eq!(go2.joint_range[7], [-0.5236, 4.5379]);
        assert_eq!(go2.joint_range[4], [-1.5708, 3.4907]);
        // Each foot is its named sphere, one per leg, in the robot file's leg order.
        assert_eq!(feet(&go2), vec![0, 1, 2, 3]);
        assert_eq!(penalized(&go2), (0..9).collect());
    }

    #[test]
    fn a_model_without_the_robot_files_names_is_refused_by_name() {
        let dir = crate::scratch::ScratchDir::new("model-test").unwrap();
        let path = dir.join("box.xml");
        std::fs::write(
            &path,
            "<mujoco><worldbody><body name='trunk'><freejoint/><geom size='0.1'/></body></worldbody></mujoco>",
        )
        .unwrap();
        let with_model = |name: &str, model: &std::path::Path| {
            let mut config = EnvConfig::for_robot(name).unwrap();
            config.model = Some(model.to_path_buf());
            RobotModel::load(&config.robot().unwrap(), 0.005)
                .unwrap_err()
                .to_string()
        };
        let err = with_model("a1", &path);
        assert!(err.contains("FR_hip_joint") && err.contains("box.xml"), "{err}");
        // The Go2's robot file asks for its root body `base`, and says that it asked.
        let err = with_model("go2", &path);
        assert!(err.contains("`base`") && err.contains("built-in robot go2"), "{err}");
        let err = with_model("a1", &dir.join("missing.xml"));
        assert!(err.contains("missing.xml"), "{err}");
    }
}
