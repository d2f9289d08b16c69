//! Task episodes drawn: the robot as MuJoCo shows it with what it was asked, a goal's disc and
//! post on the floor, or the commanded planar velocity as an arrow over the trunk beside the
//! velocity it moves at, in a grid of labelled clips (a GIF and a still strip).

use std::path::{Path, PathBuf};

use super::{create_dir, tile, write_gif, write_png, Frame, Mark, RenderError, Renderer, View};
use crate::envs::{heading_of, RobotModel};

const TILE_SIZE: (usize, usize) = (200, 150);
const FPS: f64 = 5.0;
/// Seconds of motion an arrow's length stands for: 1 m/s is a 1 m arrow.
pub const ARROW_SECONDS: f64 = 1.0;
/// The arrows start this high over the trunk.
const ARROW_HEIGHT_M: f64 = 0.3;
const ARROW_WIDTH_M: f64 = 0.03;
const GOAL_RGBA: [f32; 4] = [0.1, 0.75, 0.2, 0.55];
const COMMAND_RGBA: [f32; 4] = [0.1, 0.75, 0.2, 0.9];
const MOVES_RGBA: [f32; 4] = [0.15, 0.35, 0.95, 0.9];
/// Half the span of the velocity finite difference, in steps of the robot (0.1 s at 50 Hz).
const VELOCITY_HALF_SPAN: usize = 5;

/// What an episode asked of the robot.
#[derive(Debug, Clone, PartialEq)]
pub enum Asked {
    /// Reach this point (world frame) within `radius`.
    Goal { at: [f64; 2], radius: f64 },
    /// Move at these body-frame velocities (v_x, v_y, ω_z), one per step of the robot.
    Commands(Vec<[f64; 3]>),
}

/// One episode to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskClip {
    /// Its first label line (the way, the seed).
    pub title: String,
    /// MuJoCo's qpos at each step of the robot, from the episode's start.
    pub states: Vec<Vec<f64>>,
    /// Seconds per step of the robot.
    pub dt: f64,
    pub asked: Asked,
    /// How it ended ("reached at 6.2 s", "fell at 3.1 s"), and the colour of its label.
    pub outcome: String,
    pub color: [u8; 3],
}

/// The files of a task gallery.
#[derive(Debug, Clone)]
pub struct TaskGallery {
    pub animation: PathBuf,
    pub strip: PathBuf,
}

/// Writes `<dir>/<name>.gif` (the clips, `columns` to a row, each at about `FPS` up to its end,
/// which then holds) and `<dir>/<name>-strip.png` (the same grid at each clip's end).
pub fn write_task_gallery(
    model: &RobotModel,
    clips: &[TaskClip],
    columns: usize,
    dir: &Path,
    name: &str,
) -> Result<TaskGallery, RenderError> {
    if clips.is_empty() || clips.iter().any(|c| c.states.is_empty()) {
        return Err(RenderError::Usage(
            "a task gallery needs clips with at least one state each".into(),
        ));
    }
    create_dir(dir)?;
    let (w, h) = TILE_SIZE;
    let mut renderer = Renderer::new(model, w, h)?;
    let p = model.free_qpos_adr;
    let dt = clips[0].dt;
    let every = ((1.0 / (FPS * dt)).round() as usize).max(1);
    let mut drawn: Vec<Vec<Frame>> = Vec::new();
    for clip in clips {
        let mut frames = Vec::new();
        for t in (0..clip.states.len()).step_by(every) {
            let (view, marks, lines) = clip.at(t, p);
            let frame = renderer.frame(&clip.states[t], &view, &marks)?;
            frames.push(frame.labelled_above(&lines, clip.color));
        }
        drawn.push(frames);
    }
    let gallery = TaskGallery {
        animation: dir.join(format!("{name}.gif")),
        strip: dir.join(format!("{name}-strip.png")),
    };
    let length = drawn.iter().map(Vec::len).max().unwrap_or(1);
    let animation: Vec<Frame> = (0..length)
        .map(|i| {
            let tiles: Vec<&Frame> = drawn.iter().map(|f| &f[i.min(f.len() - 1)]).collect();
            tile(&tiles, columns, 4)
        })
        .collect();
    write_gif(&gallery.animation, &animation, 1.0 / (every as f64 * dt))?;
    write_png(&gallery.strip, &animation[length - 1])?;
    Ok(gallery)
}

impl TaskClip {
    /// What frame `t` shows: its camera, its marks and its label lines.
    fn at(&self, t: usize, free_adr: usize) -> (View, Vec<Mark>, Vec<String>) {
        let q = &self.states[t];
        let trunk = [q[free_adr], q[free_adr + 1], q[free_adr + 2]];
        let seconds = t as f64 * self.dt;
        match &self.asked {
            Asked::Goal { at, radius } => {
                let start = [self.states[0][free_adr], self.states[0][free_adr + 1]];
                let (sx, sy) = (at[0] - start[0], at[1] - start[1]);
                // Fixed over the clip: over the middle of the start and the goal, from behind
                // the start, both in the picture.
                let view = View {
                    lookat: Some([start[0] + 0.5 * sx, start[1] + 0.5 * sy, 0.0]),
                    distance: 1.6 + 1.2 * sx.hypot(sy),
                    azimuth_deg: sy.atan2(sx).to_degrees(),
                    elevation_deg: -50.0,
                    ..View::FOLLOW
                };
                let distance = (at[0] - trunk[0]).hypot(at[1] - trunk[1]);
                let marks = vec![
                    Mark::Disc {
                        center: [at[0], at[1], 0.004],
                        radius: *radius,
                        rgba: GOAL_RGBA,
                    },
                    Mark::Arrow {
                        from: [at[0], at[1], 0.0],
                        to: [at[0], at[1], 0.5],
                        width: 0.02,
                        rgba: COMMAND_RGBA,
                    },
                ];
                let lines = vec![
                    self.title.clone(),
                    format!("{seconds:4.1} s  goal {distance:.1} m away"),
                    self.outcome.clone(),
                ];
                (view, marks, lines)
            }
            Asked::Commands(commands) => {
                let c = commands[t.min(commands.len() - 1)];
                let heading = heading_of([q[free_adr + 3], q[free_adr + 4], q[free_adr + 5], q[free_adr + 6]]);
                let (cos, sin) = (heading.cos(), heading.sin());
                let commanded = [cos * c[0] - sin * c[1], sin * c[0] + cos * c[1]];
                let moving = self.planar_velocity(t, free_adr);
                let body = [cos * moving[0] + sin * moving[1], -sin * moving[0] + cos * moving[1]];
                let from = [trunk[0], trunk[1], trunk[2] + ARROW_HEIGHT_M];
                let arrow = |v: [f64; 2], rgba| Mark::Arrow {
                    from,
                    to: [from[0] + ARROW_SECONDS * v[0], from[1] + ARROW_SECONDS * v[1], from[2]],
                    width: ARROW_WIDTH_M,
                    rgba,
                };
                let lines = vec![
                    self.title.clone(),
                    format!("{seconds:4.1} s asked {:+.1} {:+.1} {:+.1}", c[0], c[1], c[2]),
                    format!("moves {:+.1} {:+.1}; {}", body[0], body[1], self.outcome),
                ];
                (
                    // Higher than the skill galleries' view, so that the arrows are seen from above.
                    View {
                        distance: 2.6,
                        elevation_deg: -35.0,
                        ..View::FOLLOW
                    },
                    vec![arrow(commanded, COMMAND_RGBA), arrow(moving, MOVES_RGBA)],
                    lines,
                )
            }
        }
    }

    /// The trunk's world planar velocity at step `t`, a central difference of its positions.
    fn planar_velocity(&self, t: usize, free_adr: usize) -> [f64; 2] {
        let (a, b) = (
            t.saturating_sub(VELOCITY_HALF_SPAN),
            (t + VELOCITY_HALF_SPAN).min(self.states.len() - 1),
        );
        if a == b {
            return [0.0; 2];
        }
        let span = (b - a) as f64 * self.dt;
        let (qa, qb) = (&self.states[a], &self.states[b]);
        [
            (qb[free_adr] - qa[free_adr]) / span,
            (qb[free_adr + 1] - qa[free_adr + 1]) / span,
        ]
    }
}
