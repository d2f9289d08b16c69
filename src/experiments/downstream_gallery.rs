//! The downstream study's gallery: MuJoCo's render of measured task episodes, the goal or the
//! command drawn.

use crate::eval::TaskEpisode;
use crate::render::{Asked, TaskClip, ARROW_SECONDS};
use crate::robot_training::RobotTrainError;
use crate::tasks::{TaskKind, TaskMethod};

use super::downstream::{headline, CellMeasure, DownstreamPlan, Way, GALLERY_EPISODES};

/// A clip shows at most this many seconds: two commands at the default 5 s each, enough of a
/// goal that is not reached.
const GALLERY_CLIP_S: f64 = 10.0;
/// A goal clip goes on this long after the arrival.
const GALLERY_AFTER_ARRIVAL_S: f64 = 0.5;

impl DownstreamPlan {
    /// gallery.gif and gallery-strip.png: the first seed's recorded episodes of flat PPO, of the
    /// best high level and of the best library (by the task's headline measure over the seeds),
    /// a row each, the same goals or commands in every row; returns the summary's line for them.
    /// A build or machine that cannot render gets a note in their place.
    pub(super) fn write_gallery(&self, measured: &[(Way, Vec<CellMeasure>)]) -> Result<String, RobotTrainError> {
        let mean = |cells: &[CellMeasure]| cells.iter().map(|c| headline(&c.summary)).sum::<f64>() / cells.len() as f64;
        let better = |a: f64, b: f64| match self.kind {
            TaskKind::Goal => a.total_cmp(&b),
            TaskKind::Velocity => b.total_cmp(&a),
        };
        let best = |method: TaskMethod| {
            measured
                .iter()
                .filter(|(w, _)| w.method == method)
                .max_by(|(_, a), (_, b)| better(mean(a), mean(b)))
        };
        let rows: Vec<&(Way, Vec<CellMeasure>)> = [TaskMethod::Flat, TaskMethod::Hierarchical, TaskMethod::Library]
            .into_iter()
            .filter_map(best)
            .collect();
        let mut clips = Vec::new();
        let mut model = None;
        for (way, cells) in &rows {
            let config = self.configure(way, 0);
            let (robot, dt) = crate::task_training::task_model(&config)?;
            let per_point = if way.method == TaskMethod::Flat {
                1
            } else {
                config.task.hold_steps
            };
            let title = format!("{} (seed {})", way.name(), config.seed);
            clips.extend(
                cells[0]
                    .summary
                    .measured
                    .iter()
                    .take(GALLERY_EPISODES)
                    .map(|e| self.clip(e, &title, dt, per_point, robot.free_qpos_adr)),
            );
            model.get_or_insert(robot);
        }
        let Some(model) = model else { return Ok(String::new()) };
        let columns = GALLERY_EPISODES.min(self.base.task.eval_episodes);
        match crate::render::write_task_gallery(&model, &clips, columns, &self.dir(), "gallery") {
            Ok(_) => {
                let names: Vec<String> = rows.iter().map(|(w, _)| w.name()).collect();
                Ok(format!(
                    "\nGallery ([animation](gallery.gif), [still](gallery-strip.png): each clip's end): the \
                     first {columns} measured episodes of {}, a row each, the same {} in every row; {}.\n",
                    names.join(", "),
                    match self.kind {
                        TaskKind::Goal => "goals",
                        TaskKind::Velocity => "commands",
                    },
                    match self.kind {
                        TaskKind::Goal =>
                            "the goal's disc is its success radius, the label its distance and how the episode ended"
                                .to_string(),
                        TaskKind::Velocity => format!(
                            "green arrow: the command, blue: the trunk's planar velocity ({ARROW_SECONDS:.1} m per \
                             m/s); labels: the command (v_x, v_y in m/s, ω_z in rad/s), the trunk's body-frame \
                             (v_x, v_y), and the episode's mean planar speed error"
                        ),
                    }
                ))
            }
            Err(e @ (crate::render::RenderError::NotBuilt | crate::render::RenderError::NoOpenGl(_))) => {
                eprintln!("warning: no task gallery: {e}");
                Ok(format!("\n- task gallery not drawn: {e}\n"))
            }
            Err(e) => Err(RobotTrainError::Other(format!("task gallery: {e}"))),
        }
    }

    /// One recorded episode as the gallery draws it; `per_point` steps of the robot per point of its path.
    fn clip(&self, e: &TaskEpisode, title: &str, dt: f64, per_point: usize, free_adr: usize) -> TaskClip {
        let seconds = |steps: usize| steps as f64 * dt;
        let end = e.states.len();
        let (asked, shown, outcome, color) = match self.kind {
            TaskKind::Goal => {
                let start = e.states.first().map_or([0.0; 2], |q| [q[free_adr], q[free_adr + 1]]);
                let asked = Asked::Goal {
                    at: [start[0] + e.goal[0], start[1] + e.goal[1]],
                    radius: self.base.task.goal.success_radius,
                };
                match e.arrived_at {
                    Some(point) => {
                        let arrival = point * per_point;
                        let shown = (arrival + (GALLERY_AFTER_ARRIVAL_S / dt) as usize).min(end);
                        (
                            asked,
                            shown,
                            format!("reached at {:.1} s", seconds(arrival)),
                            REACHED_COLOR,
                        )
                    }
                    None if e.fell => (asked, end, format!("fell at {:.1} s", seconds(end)), FELL_COLOR),
                    None => (
                        asked,
                        end.min((GALLERY_CLIP_S / dt) as usize),
                        format!("not reached in {:.0} s", seconds(end)),
                        MISSED_COLOR,
                    ),
                }
            }
            TaskKind::Velocity => {
                let shown = end.min((GALLERY_CLIP_S / dt) as usize);
                let error = e.lin_vel_error / e.steps.max(1.0);
                let (outcome, color) = if e.fell {
                    (format!("fell at {:.1} s", seconds(end)), FELL_COLOR)
                } else {
                    (
                        format!("{error:.2} m/s off"),
                        if error < self.base.task.velocity.tolerance {
                            REACHED_COLOR
                        } else {
                            MISSED_COLOR
                        },
                    )
                };
                (
                    Asked::Commands(e.commands[..shown.min(e.commands.len())].to_vec()),
                    shown,
                    outcome,
                    color,
                )
            }
        };
        TaskClip {
            title: title.into(),
            states: e.states[..shown].to_vec(),
            dt,
            asked,
            outcome,
            color,
        }
    }
}

/// Label colours: the goal reached (the commands tracked: a mean error under task.velocity's
/// tolerance), fallen, neither.
const REACHED_COLOR: [u8; 3] = [25, 120, 55];
const FELL_COLOR: [u8; 3] = [175, 35, 35];
const MISSED_COLOR: [u8; 3] = [150, 100, 20];
