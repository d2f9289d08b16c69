//! Seeing the skills. MuJoCo's own renderer (headless, through EGL) draws each skill's
//! evaluation rollout (settled pose, mean action, randomization off) from a camera that follows
//! the trunk; the frames become per-skill GIFs and MP4s, a gallery with every skill of a run
//! side by side, and a still frame strip.

mod encode;
mod frame;
#[cfg(feature = "render")]
mod scene;
mod task;

use std::ops::Range;
use std::path::{Path, PathBuf};

pub use encode::{ffmpeg_available, write_gif, write_mp4, write_png};
pub use frame::{tile, Frame};
pub use task::{write_task_gallery, Asked, TaskClip, TaskGallery, ARROW_SECONDS};

use crate::envs::{RobotEnvError, RobotModel};
use crate::eval::{EvalError, EvaluatedSkills, SkillAudit, SkillTrajectory};

/// The Debian/Ubuntu packages that give EGL with an OpenGL driver (Mesa's software one where
/// there is no GPU).
pub const EGL_PACKAGES: &str = "libegl1 libegl-mesa0 libgl1-mesa-dri";

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("this modskill was built without the `render` feature: rebuild it with `--features render`")]
    NotBuilt,
    #[error(
        "MuJoCo's renderer cannot open an OpenGL context through EGL ({0}); install EGL and an OpenGL \
         driver (Debian/Ubuntu: `apt-get install {EGL_PACKAGES}`)"
    )]
    NoOpenGl(String),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{0}")]
    Encode(String),
    #[error("{0}")]
    Usage(String),
    #[error(transparent)]
    Eval(#[from] EvalError),
}

impl RenderError {
    fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Frame sizes and rates.
const VIDEO_SIZE: (usize, usize) = (480, 360);
const TILE_SIZE: (usize, usize) = (160, 120);
const GIF_FPS: f64 = 25.0;
/// The gallery is committed to results/ for every variant: fewer frames keep it small.
const GALLERY_FPS: f64 = 10.0;
const GALLERY_COLUMNS: usize = 4;
/// At most this many skills in a gallery (N_k = 100 would make a 25-row GIF).
const GALLERY_SKILLS: usize = 16;
/// Each gallery loop: this many seconds after the start transient, or before the fall.
const GALLERY_LOOP_S: f64 = 3.0;
/// The strip's frames: at these fractions of each rollout.
const STRIP_TIMES: [f64; 3] = [0.0, 0.5, 1.0];
const STRIP_SKILLS_PER_ROW: usize = 4;

/// Where the camera looks from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// The point looked at; `None`: over the trunk, at `lookat_height`.
    pub lookat: Option<[f64; 3]>,
    pub lookat_height: f64,
    pub distance: f64,
    pub azimuth_deg: f64,
    pub elevation_deg: f64,
}

impl View {
    /// Behind the robot's left shoulder, slightly above, following the trunk at a fixed height,
    /// so that a fall is seen as one.
    pub const FOLLOW: View = View {
        lookat: None,
        lookat_height: 0.2,
        distance: 1.3,
        azimuth_deg: 135.0,
        elevation_deg: -18.0,
    };
}

/// Something drawn into the scene that is not the model: what a task asked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mark {
    /// A flat disc on the floor (a goal's region).
    Disc {
        center: [f64; 3],
        radius: f64,
        rgba: [f32; 4],
    },
    /// An arrow from `from` to `to` (a velocity, a post).
    Arrow {
        from: [f64; 3],
        to: [f64; 3],
        width: f64,
        rgba: [f32; 4],
    },
}

/// What one skill did, as its picture's label says it and colours it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SkillKind {
    /// Gets somewhere: net world speed above eval.moving_speed, no fall.
    Travels,
    /// Moves (mean world speed above eval.moving_speed) but ends near its start: it circles.
    Circles,
    /// Stays where it is (it may still step, sway or turn on the spot).
    Pose,
    Falls,
}

impl SkillKind {
    pub fn of(trajectory: &SkillTrajectory, audit: &SkillAudit) -> Self {
        if trajectory.fell_at.is_some() {
            Self::Falls
        } else if audit.travels {
            Self::Travels
        } else if audit.moves {
            Self::Circles
        } else {
            Self::Pose
        }
    }

    fn color(self) -> [u8; 3] {
        match self {
            Self::Travels => [25, 120, 55],
            Self::Circles => [150, 100, 20],
            Self::Pose => [60, 80, 120],
            Self::Falls => [175, 35, 35],
        }
    }
}

/// The label of a skill's picture: its number, mean world speed and kind, and its audit flags.
pub fn skill_label(trajectory: &SkillTrajectory, audit: &SkillAudit) -> (Vec<String>, [u8; 3]) {
    let kind = SkillKind::of(trajectory, audit);
    let mut second = match (kind, trajectory.fell_at) {
        (SkillKind::Falls, Some(t)) => format!("falls at {t:.1} s"),
        (SkillKind::Travels, _) => format!("travels, {:.2} net", audit.net_speed),
        (SkillKind::Circles, _) => "moves, ends near start".to_string(),
        _ => "pose".to_string(),
    };
    for flag in &audit.physics.flags {
        second.push_str(", ");
        second.push_str(flag.name());
    }
    let first = format!("skill {}  {:.2} m/s", trajectory.skill, audit.mean_speed);
    (vec![first, second], kind.color())
}

/// The skills a gallery shows, by their mean world speeds: all of them up to `GALLERY_SKILLS`;
/// beyond, that many spread evenly over the skills ordered by speed, slowest and fastest
/// included, in skill order.
pub fn gallery_skills(mean_speeds: &[f64]) -> Vec<usize> {
    let n = mean_speeds.len();
    if n <= GALLERY_SKILLS {
        return (0..n).collect();
    }
    let mut by_speed: Vec<usize> = (0..n).collect();
    by_speed.sort_by(|&a, &b| mean_speeds[a].total_cmp(&mean_speeds[b]).then(a.cmp(&b)));
    let mut shown: Vec<usize> = (0..GALLERY_SKILLS)
        .map(|i| by_speed[(i * (n - 1) + (GALLERY_SKILLS - 1) / 2) / (GALLERY_SKILLS - 1)])
        .collect();
    shown.sort_unstable();
    shown.dedup();
    shown
}

/// Every `stride`-th state of `steps` of a rollout, as MuJoCo draws it.
fn clip(
    renderer: &mut Renderer,
    trajectory: &SkillTrajectory,
    steps: Range<usize>,
    stride: usize,
) -> Result<Vec<Frame>, RenderError> {
    trajectory.qpos[steps]
        .iter()
        .step_by(stride)
        .map(|q| renderer.frame(q, &View::FOLLOW, &[]))
        .collect()
}

/// The policy steps a gallery loop shows: the `GALLERY_LOOP_S` before a fall, or those after
/// the start transient of `transient_s`.
fn loop_steps(trajectory: &SkillTrajectory, transient_s: f64) -> Range<usize> {
    let steps = |s: f64| (s / trajectory.dt).round() as usize;
    let n = trajectory.qpos.len();
    let start = match trajectory.fell_at {
        Some(_) => n.saturating_sub(steps(GALLERY_LOOP_S)),
        None => steps(transient_s).min(n.saturating_sub(steps(GALLERY_LOOP_S))),
    };
    start..(start + steps(GALLERY_LOOP_S)).min(n)
}

/// Policy steps per frame at `fps`.
fn stride(trajectory: &SkillTrajectory, fps: f64) -> usize {
    ((1.0 / (fps * trajectory.dt)).round() as usize).max(1)
}

#[cfg(feature = "render")]
use scene::SceneRenderer as Renderer;

/// Without the `render` feature there is nothing to draw with.
#[cfg(not(feature = "render"))]
struct Renderer;

#[cfg(not(feature = "render"))]
impl Renderer {
    fn new(_: &RobotModel, _: usize, _: usize) -> Result<Self, RenderError> {
        Err(RenderError::NotBuilt)
    }

    fn frame(&mut self, _: &[f64], _: &View, _: &[Mark]) -> Result<Frame, RenderError> {
        Err(RenderError::NotBuilt)
    }
}

fn model(skills: &EvaluatedSkills) -> Result<RobotModel, RenderError> {
    RobotModel::for_config(&skills.robot, &skills.env)
        .map_err(|e| RenderError::Eval(EvalError::Robot(RobotEnvError::from(e))))
}

fn create_dir(dir: &Path) -> Result<(), RenderError> {
    std::fs::create_dir_all(dir).map_err(|e| RenderError::io(dir, e))
}

/// Writes skill<K>.gif for each skill of `which` into `dir`, and skill<K>.mp4 (every policy
/// step) when ffmpeg is on the PATH. Returns the files written.
pub fn render_skills(skills: &EvaluatedSkills, which: &[usize], dir: &Path) -> Result<Vec<PathBuf>, RenderError> {
    create_dir(dir)?;
    let (w, h) = VIDEO_SIZE;
    let mut renderer = Renderer::new(&model(skills)?, w, h)?;
    let mp4 = ffmpeg_available();
    let mut written = Vec::new();
    for &k in which {
        let (trajectory, audit) = skills
            .trajectories
            .iter()
            .zip(&skills.audits)
            .find(|(t, _)| t.skill == k)
            .ok_or_else(|| RenderError::Usage(format!("skill {k} was not rolled out")))?;
        if trajectory.qpos.is_empty() {
            eprintln!("skill {k} fell before its first step: nothing to draw");
            continue;
        }
        let (lines, color) = skill_label(trajectory, audit);
        // The MP4 shows every policy step, the GIF every `every`-th: draw only what is written.
        let every = stride(trajectory, GIF_FPS);
        let drawn = if mp4 { 1 } else { every };
        let mut frames = clip(&mut renderer, trajectory, 0..trajectory.qpos.len(), drawn)?;
        frames.iter_mut().for_each(|f| f.label(&lines, color));
        let gif_frames: Vec<Frame> = frames.iter().step_by(every / drawn).cloned().collect();
        let gif = dir.join(format!("skill{k}.gif"));
        write_gif(&gif, &gif_frames, 1.0 / (every as f64 * trajectory.dt))?;
        written.push(gif);
        if mp4 {
            let path = dir.join(format!("skill{k}.mp4"));
            write_mp4(&path, &frames, 1.0 / trajectory.dt)?;
            written.push(path);
        }
    }
    Ok(written)
}

/// The files of a run's gallery.
#[derive(Debug, Clone)]
pub struct Gallery {
    /// The shown skills' rollouts looping side by side, each labelled.
    pub animation: PathBuf,
    /// The shown skills at the start, middle and end of their loops.
    pub strip: PathBuf,
    /// Which skills it shows (`gallery_skills`).
    pub skills: Vec<usize>,
}

/// Writes `<dir>/<name>.gif` (the `gallery_skills` in a grid of labelled loops of
/// `GALLERY_LOOP_S`: after the start transient of `transient_s`, or up to its fall, which then
/// holds) and `<dir>/<name>-strip.png`.
pub fn write_gallery(
    skills: &EvaluatedSkills,
    transient_s: f64,
    dir: &Path,
    name: &str,
) -> Result<Gallery, RenderError> {
    create_dir(dir)?;
    let (w, h) = TILE_SIZE;
    let mut renderer = Renderer::new(&model(skills)?, w, h)?;
    let speeds: Vec<f64> = skills.audits.iter().map(|a| a.mean_speed).collect();
    let shown = gallery_skills(&speeds);
    let mut clips = Vec::new();
    let every = skills.trajectories.first().map_or(1, |t| stride(t, GALLERY_FPS));
    for trajectory in shown.iter().map(|&k| &skills.trajectories[k]) {
        let steps = loop_steps(trajectory, transient_s);
        let frames = clip(&mut renderer, trajectory, steps, every)?;
        clips.push(if frames.is_empty() {
            vec![Frame::filled(w, h, [0, 0, 0])]
        } else {
            frames
        });
    }
    let labels: Vec<_> = shown
        .iter()
        .map(|&k| skill_label(&skills.trajectories[k], &skills.audits[k]))
        .collect();
    let length = clips.iter().map(Vec::len).max().unwrap_or(1);
    let labelled = |skill: usize, i: usize| {
        let clip = &clips[skill];
        let mut frame = clip[i.min(clip.len() - 1)].clone();
        frame.label(&labels[skill].0, labels[skill].1);
        frame
    };
    let gallery = Gallery {
        animation: dir.join(format!("{name}.gif")),
        strip: dir.join(format!("{name}-strip.png")),
        skills: shown.clone(),
    };
    let animation: Vec<Frame> = (0..length)
        .map(|i| {
            let tiles: Vec<Frame> = (0..clips.len()).map(|k| labelled(k, i)).collect();
            tile(&tiles.iter().collect::<Vec<_>>(), GALLERY_COLUMNS, 4)
        })
        .collect();
    let dt = skills.trajectories.first().map_or(1.0 / GALLERY_FPS, |t| t.dt);
    write_gif(&gallery.animation, &animation, 1.0 / (every as f64 * dt))?;
    let strips: Vec<Frame> = (0..clips.len())
        .map(|k| {
            let clip = &clips[k];
            let at = |fraction: f64| (fraction * (clip.len() - 1) as f64).round() as usize;
            let mut frames = vec![labelled(k, at(STRIP_TIMES[0]))];
            frames.extend(STRIP_TIMES[1..].iter().map(|&f| clip[at(f)].clone()));
            tile(&frames.iter().collect::<Vec<_>>(), STRIP_TIMES.len(), 1)
        })
        .collect();
    write_png(
        &gallery.strip,
        &tile(&strips.iter().collect::<Vec<_>>(), STRIP_SKILLS_PER_ROW, 6),
    )?;
    Ok(gallery)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gallery_of_many_skills_spans_their_speeds() {
        assert_eq!(gallery_skills(&[0.3, 0.1, 0.2]), vec![0, 1, 2]);
        // 100 skills, skill k at speed (99 − k) / 10: the fastest is skill 0, the slowest 99.
        let speeds: Vec<f64> = (0..100).map(|k| (99 - k) as f64 / 10.0).collect();
        let shown = gallery_skills(&speeds);
        assert_eq!(shown.len(), GALLERY_SKILLS);
        assert_eq!((shown[0], shown[GALLERY_SKILLS - 1]), (0, 99));
        assert!(shown.windows(2).all(|w| w[0] < w[1]), "{shown:?}");
        // Evenly spread: neighbours 6 or 7 ranks apart (99 / 15 = 6.6).
        assert!(shown.windows(2).all(|w| (6..=7).contains(&(w[1] - w[0]))), "{shown:?}");
    }
}
