//! MuJoCo's own renderer, headless through EGL, drawing recorded qpos from a camera that
//! follows the trunk (or looks at a fixed point), with marks of our own in the scene.

use mujoco_rs::prelude::*;
use mujoco_rs::renderer::MjRenderer;

use super::frame::Frame;
use super::{Mark, RenderError, View};
use crate::envs::RobotModel;

/// The most marks one frame draws (a goal's disc and post, two arrows).
const MAX_MARKS: usize = 8;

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
        let renderer = MjRenderer::builder()
            .width(width as u32)
            .height(height as u32)
            .rgb(true)
            .depth(false)
            .num_visual_user_geom(MAX_MARKS as u32)
            .camera(MjvCamera::new_free(data.model()))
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

    /// The model in the state `qpos`, seen from `view`, with `marks` drawn.
    pub fn frame(&mut self, qpos: &[f64], view: &View, marks: &[Mark]) -> Result<Frame, RenderError> {
        if marks.len() > MAX_MARKS {
            return Err(RenderError::Usage(format!(
                "a frame draws at most {MAX_MARKS} marks, not {}",
                marks.len()
            )));
        }
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.forward_kinematics();
        let p = self.free_qpos_adr;
        let camera = self.renderer.camera_mut();
        camera.distance = view.distance;
        camera.azimuth = view.azimuth_deg;
        camera.elevation = view.elevation_deg;
        camera.lookat = view.lookat.unwrap_or([qpos[p], qpos[p + 1], view.lookat_height]);
        let scene = self.renderer.user_scene_mut();
        scene.clear_geom();
        for mark in marks {
            let (kind, size, pos, mat, rgba) = mark.geom();
            // SAFETY: a decoration geom of no material or texture (matid = texid = −1, objid
            // unused): nothing the context indexes.
            unsafe {
                scene.create_geom(kind, Some(size), Some(pos), Some(mat), Some(rgba));
            }
        }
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

impl Mark {
    /// The MuJoCo geom that draws it: type, size, position, orientation (row-major), colour.
    fn geom(&self) -> (MjtGeom, [f64; 3], [f64; 3], [f64; 9], [f32; 4]) {
        match *self {
            Mark::Disc { center, radius, rgba } => (
                MjtGeom::mjGEOM_CYLINDER,
                // A cylinder's size is its radius and half-height.
                [radius, 0.002, 0.0],
                center,
                [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                rgba,
            ),
            Mark::Arrow { from, to, width, rgba } => {
                let d = [to[0] - from[0], to[1] - from[1], to[2] - from[2]];
                let length = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(1e-9);
                (
                    MjtGeom::mjGEOM_ARROW,
                    [width, width, length],
                    from,
                    frame_with_z_along(d.map(|x| x / length)),
                    rgba,
                )
            }
        }
    }
}

/// A rotation whose third column (the geom's z, along which MuJoCo draws an arrow) is `z`.
fn frame_with_z_along(z: [f64; 3]) -> [f64; 9] {
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let helper = if z[2].abs() < 0.9 {
        [0.0, 0.0, 1.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    let x = cross(helper, z);
    let norm = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
    let x = x.map(|v| v / norm);
    let y = cross(z, x);
    [x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2]]
}
