//! The goal-reaching gallery seen from above: for each way of solving the task, the trunk's
//! path of each measured episode from its start, its goal (a ring of the success radius), green
//! where reached, grey where not, red where the robot fell.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

use super::plots::register_font;

/// One episode as drawn: its path and goal relative to its start (m).
pub struct EpisodePath {
    pub path: Vec<(f64, f64)>,
    pub goal: (f64, f64),
    pub reached: bool,
    pub fell: bool,
}

/// One panel: a way's label and its episodes.
pub struct PathPanel {
    pub label: String,
    pub episodes: Vec<EpisodePath>,
}

const REACHED: RGBColor = RGBColor(44, 160, 44);
const MISSED: RGBColor = RGBColor(150, 150, 150);
const FELL: RGBColor = RGBColor(214, 39, 40);

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    panels: &[PathPanel],
    columns: usize,
    extent: f64,
    success_radius: f64,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let rows = panels.len().div_ceil(columns);
    let areas = root.split_evenly((rows, columns));
    for (area, panel) in areas.iter().zip(panels) {
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.label, ("sans-serif", 16))
            .margin(6)
            .x_label_area_size(24)
            .y_label_area_size(32)
            .build_cartesian_2d(-extent..extent, -extent..extent)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .label_style(("sans-serif", 11))
            .x_labels(5)
            .y_labels(5)
            .draw()
            .map_err(|e| e.to_string())?;
        let pixels_per_m = area.dim_in_pixel().0 as f64 / (2.0 * extent);
        for e in &panel.episodes {
            let color = if e.fell {
                FELL
            } else if e.reached {
                REACHED
            } else {
                MISSED
            };
            chart
                .draw_series(LineSeries::new(e.path.iter().copied(), color.stroke_width(1)))
                .map_err(|e| e.to_string())?;
            let ring = (success_radius * pixels_per_m * 0.8).max(2.0) as i32;
            chart
                .draw_series(std::iter::once(Circle::new(e.goal, ring, color.stroke_width(1))))
                .map_err(|e| e.to_string())?;
        }
        chart
            .draw_series(std::iter::once(Cross::new((0.0, 0.0), 4, BLACK.stroke_width(1))))
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

/// Writes `stem.png` and `stem.svg`: the panels in rows of `columns`, each ±`extent` m.
pub fn plot_episode_paths(
    stem: &Path,
    panels: &[PathPanel],
    columns: usize,
    extent: f64,
    success_radius: f64,
) -> Result<(), String> {
    register_font();
    let rows = panels.len().div_ceil(columns) as u32;
    let size = (300 * columns as u32, 300 * rows);
    let png = stem.with_extension("png");
    draw(
        BitMapBackend::new(&png, size).into_drawing_area(),
        panels,
        columns,
        extent,
        success_radius,
    )
    .map_err(|e| format!("{}: {e}", png.display()))?;
    let svg = stem.with_extension("svg");
    draw(
        SVGBackend::new(&svg, size).into_drawing_area(),
        panels,
        columns,
        extent,
        success_radius,
    )
    .map_err(|e| format!("{}: {e}", svg.display()))
}
