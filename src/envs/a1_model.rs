//! The A1's MuJoCo model: the built-in MJCF (or a user's), and the indices the env needs,
//! resolved once by name so that any MJCF with the same joint and body names works.

use mujoco_rs::mujoco_c::{mjtBias, mjtCone, mjtGain, mjtJoint, mjtTrn};
use mujoco_rs::prelude::*;
use std::path::Path;
use std::sync::Once;

use super::config::{A1Config, FrictionCone};

/// The built-in model, written from ../shared/a1-spec.md.
pub const A1_MJCF: &str = include_str!("a1.xml");

pub const LEGS: [&str; 4] = ["FR", "FL", "RR", "RL"];
const LEG_JOINTS: [&str; 3] = ["hip", "thigh", "calf"];

/// The 12 actuated joints in the order of actions and observations: FR, FL, RR, RL × hip, thigh, calf.
pub fn joint_names() -> [String; 12] {
    std::array::from_fn(|i| format!("{}_{}_joint", LEGS[i / 3], LEG_JOINTS[i % 3]))
}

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
    /// A foot (the sphere geoms of a calf body) of leg 0..4 (FR, FL, RR, RL). Foot contacts are
    /// the gait, not collisions.
    Foot { leg: u8 },
    /// A trunk (bit 0), thigh (bits 1–4) or calf (bits 5–8) geom: touching the ground counts as a
    /// collision of that body; bit 0 also ends the episode.
    Penalized { body_bit: u8 },
    /// A hip geom. The spec's trunk box is only 0.04 m half-wide, so a robot on its side rests on
    /// its hip cylinders with the trunk in the air: a hip on the ground ends the episode as a
    /// trunk contact does (Table I's collision count stays trunk/thigh/calf).
    Hip,
    /// Anything else (visual geoms, other bodies).
    Other,
}

/// The trunk's bit in the collision mask.
pub const TRUNK_BIT: u8 = 0;

/// A compiled A1 model and the addresses into it.
#[derive(Debug)]
pub struct A1Model {
    pub model: MjModel,
    /// Where it came from, for messages.
    pub origin: String,
    pub trunk_body: usize,
    pub free_qpos_adr: usize,
    pub free_dof_adr: usize,
    pub joint_qpos_adr: [usize; 12],
    pub joint_dof_adr: [usize; 12],
    /// Index into ctrl of the motor driving each joint.
    pub joint_ctrl_adr: [usize; 12],
    pub joint_range: [[f64; 2]; 12],
    pub geom_role: Vec<GeomRole>,
    /// Bodies of the legs (hips, thighs, calves): what `link_mass_scale` scales.
    pub leg_bodies: Vec<usize>,
}

impl A1Model {
    /// The built-in model, or the MJCF at `path`; its timestep is set to `sim_dt`.
    pub fn load(path: Option<&Path>, sim_dt: f64) -> Result<Self, ModelError> {
        route_mujoco_messages();
        let (model, origin) = match path {
            None => (MjModel::from_xml_string(A1_MJCF), "the built-in A1 model".to_string()),
            Some(p) => (MjModel::from_xml(p), format!("model file {}", p.display())),
        };
        let mut model = model.map_err(|e| ModelError::Load {
            origin: origin.clone(),
            message: e.to_string(),
        })?;
        model.opt_mut().timestep = sim_dt;
        Self::resolve(model, origin)
    }

    /// The model `config` names, with the config's physics written into it: the timestep, the
    /// passive joint damping and friction of `[env.motor]`, the contact settings of
    /// `[env.contact]` (each only where the config sets it; otherwise the model file's own).
    pub fn for_config(config: &A1Config) -> Result<Self, ModelError> {
        let mut a1 = Self::load(config.model.as_deref(), config.sim_dt)?;
        let dofs = a1.joint_dof_adr;
        if let Some(damping) = config.motor.joint_damping {
            dofs.iter().for_each(|&d| a1.model.dof_damping_mut()[d] = damping);
        }
        if let Some(friction) = config.motor.joint_frictionloss {
            dofs.iter().for_each(|&d| a1.model.dof_frictionloss_mut()[d] = friction);
        }
        let opt = a1.model.opt_mut();
        if let Some(cone) = config.contact.cone {
            opt.cone = match cone {
                FrictionCone::Pyramidal => mjtCone::mjCONE_PYRAMIDAL,
                FrictionCone::Elliptic => mjtCone::mjCONE_ELLIPTIC,
            } as i32;
        }
        if let Some(impratio) = config.contact.impratio {
            opt.impratio = impratio;
        }
        Ok(a1)
    }

    fn resolve(mut model: MjModel, origin: String) -> Result<Self, ModelError> {
        let structure = |what: String| ModelError::Structure {
            origin: origin.clone(),
            what,
        };
        let body = |model: &MjModel, name: &str| {
            model
                .name_to_id(MjtObjBase::mjOBJ_BODY, name)
                .ok_or_else(|| structure(format!("has no body named `{name}`")))
        };

        let trunk_body = body(&model, "trunk")?;
        let free_joint = (0..model.njnt() as usize)
            .find(|&j| model.jnt_type()[j] == mjtJoint::mjJNT_FREE && model.jnt_bodyid()[j] as usize == trunk_body)
            .ok_or_else(|| structure("the body `trunk` has no free joint".into()))?;
        let free_qpos_adr = model.jnt_qposadr()[free_joint] as usize;
        let free_dof_adr = model.jnt_dofadr()[free_joint] as usize;

        let names = joint_names();
        let mut joint_ids = [0usize; 12];
        for (i, name) in names.iter().enumerate() {
            let id = model
                .name_to_id(MjtObjBase::mjOBJ_JOINT, name)
                .ok_or_else(|| structure(format!("has no joint named `{name}`")))?;
            if model.jnt_type()[id] != mjtJoint::mjJNT_HINGE {
                return Err(structure(format!("joint `{name}` is not a hinge")));
            }
            joint_ids[i] = id;
        }
        let joint_qpos_adr = joint_ids.map(|j| model.jnt_qposadr()[j] as usize);
        let joint_dof_adr = joint_ids.map(|j| model.jnt_dofadr()[j] as usize);
        let joint_range = joint_ids.map(|j| model.jnt_range()[j]);

        let mut joint_ctrl_adr = [usize::MAX; 12];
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
            return Err(structure(format!("no actuator drives joint `{}`", names[i])));
        }
        Self::make_torque_motors(&mut model, &joint_ctrl_adr);

        let (thighs, calves) = (
            LEGS.map(|leg| body(&model, &format!("{leg}_thigh"))),
            LEGS.map(|leg| body(&model, &format!("{leg}_calf"))),
        );
        let hips: Vec<usize> = LEGS
            .map(|leg| body(&model, &format!("{leg}_hip")))
            .into_iter()
            .collect::<Result<_, _>>()?;
        let thighs: Vec<usize> = thighs.into_iter().collect::<Result<_, _>>()?;
        let calves: Vec<usize> = calves.into_iter().collect::<Result<_, _>>()?;
        let body_bit = |b: usize| -> Option<u8> {
            if b == trunk_body {
                return Some(TRUNK_BIT);
            }
            let leg = |set: &[usize], offset: u8| set.iter().position(|&x| x == b).map(|i| offset + i as u8);
            leg(&thighs, 1).or_else(|| leg(&calves, 5))
        };
        let is_sphere = |g: usize| model.geom_type()[g] == MjtGeomBase::mjGEOM_SPHERE;
        let geom_role = (0..model.ngeom() as usize)
            .map(|g| {
                let b = model.geom_bodyid()[g] as usize;
                if b == 0 {
                    GeomRole::Ground
                } else if let Some(leg) = calves.iter().position(|&c| c == b).filter(|_| is_sphere(g)) {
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

    /// modskill runs its own PD controller, so every actuator of the 12 joints becomes a plain
    /// torque motor (gain 1, no bias, gear 1, unclipped): a position-servo model such as the
    /// Menagerie A1 works unchanged.
    fn make_torque_motors(model: &mut MjModel, ctrl_adr: &[usize; 12]) {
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

    #[test]
    fn built_in_model_has_the_spec_figures() {
        let a1 = A1Model::load(None, 0.005).unwrap();
        let m = &a1.model;
        let total: f64 = m.body_mass().iter().sum();
        assert!((total - 12.45).abs() < 0.02, "total mass {total}");
        assert_eq!(m.nu(), 12);
        assert_eq!(m.nq(), 19);
        assert!((m.opt().timestep - 0.005).abs() < 1e-12);
        assert_eq!(a1.joint_range[2], [-2.69653, -0.916298]);
        let feet: Vec<u8> = a1
            .geom_role
            .iter()
            .filter_map(|r| {
                if let GeomRole::Foot { leg } = r {
                    Some(*leg)
                } else {
                    None
                }
            })
            .collect();
        assert_eq!(feet, vec![0, 1, 2, 3]);
        assert_eq!(a1.leg_bodies.len(), 12);
        let penalized: std::collections::BTreeSet<u8> = a1
            .geom_role
            .iter()
            .filter_map(|r| match r {
                GeomRole::Penalized { body_bit } => Some(*body_bit),
                _ => None,
            })
            .collect();
        assert_eq!(penalized, (0..9).collect());
    }

    #[test]
    fn a_model_without_the_a1_names_is_refused_by_name() {
        let dir = std::env::temp_dir().join("modskill-model-test");
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("box.xml");
        std::fs::write(
            &path,
            "<mujoco><worldbody><body name='trunk'><freejoint/><geom size='0.1'/></body></worldbody></mujoco>",
        )
        .unwrap();
        let err = A1Model::load(Some(&path), 0.005).unwrap_err().to_string();
        assert!(err.contains("FR_hip_joint"), "{err}");
        assert!(err.contains("box.xml"), "{err}");
        let err = A1Model::load(Some(&dir.join("missing.xml")), 0.005)
            .unwrap_err()
            .to_string();
        assert!(err.contains("missing.xml"), "{err}");
    }
}
