//! MuJoCo's own renderer, headless through EGL, drawing recorded qpos from a camera that
//! follows the trunk.

use mujoco_rs::prelude::*;
use mujoco_rs::renderer::MjRenderer;

use super::frame::Frame;
use super::RenderError;
use crate::envs::RobotModel;

/// Where the camera looks from: behind the robot's left shoulder, slightly above.
const CAMERA_DISTANCE_M: f64 = 1.3;
const CAMERA_AZIMUTH_DEG: f64 = 135.0;
const CAMERA_ELEVATION_DEG: f64 = -18.0;
/// The height the camera looks at, whatever the trunk does, so that a fall is seen as one.
const LOOKAT_HEIGHT_M: f64 = 0.2;

/// Draws states of one model at a fixed size.
pub struct SceneRenderer {
    data: MjData<Box<MjModel>>,
    renderer: MjRenderer,
    free_qpos_adr: usize,
    width: usize,
    height: usize,
}

impl SceneRenderer {
    pub fn new(a1: &RobotModel, width: usize, height: usize) -> Result<Self, RenderError> {
        let global = &a1.model.vis().global;
        let (max_w, max_h) = (global.offwidth as usize, global.offheight as usize);
        if width > max_w || height > max_h {
            return Err(RenderError::Usage(format!(
                "{} renders at most {max_w}×{max_h} (its <visual><global offwidth offheight>), not {width}×{height}",
                a1.origin
            )));
        }
        let data = MjData::new(Box::new(a1.model.clone()));
        let mut camera = MjvCamera::new_free(data.model());
        camera.distance = CAMERA_DISTANCE_M;
        camera.azimuth = CAMERA_AZIMUTH_DEG;
        camera.elevation = CAMERA_ELEVATION_DEG;
        let renderer = MjRenderer::builder()
            .width(width as u32)
            .height(height as u32)
            .rgb(true)
            .depth(false)
            .camera(camera)
            .build(data.model())
            .map_err(|e| RenderError::NoOpenGl(e.to_string()))?;
        Ok(Self {
            data,
            renderer,
            free_qpos_adr: a1.free_qpos_adr,
            width,
            height,
        })
    }

    /// The model in the state `qpos`, the camera over its trunk.
    pub fn frame(&mut self, qpos: &[f64]) -> Result<Frame, RenderError> {
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.forward_kinematics();
        let p = self.free_qpos_adr;
        self.renderer.camera_mut().lookat = [qpos[p], qpos[p + 1], LOOKAT_HEIGHT_M];
        let failed = |e: mujoco_rs::renderer::RendererError| RenderError::NoOpenGl(e.to_string());
        self.renderer.sync_data(&mut self.data).map_err(failed)?;
        self.renderer.render().map_err(failed)?;
        let rgb = self.renderer.rgb_flat().expect("RGB rendering is on").to_vec();
        Ok(Frame {
            width: self.width,
            height: self.height,
            rgb,
        })
    }
}
