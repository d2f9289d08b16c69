//! The transfer figure: for each variant and each other physics, what became of its skills
//! there (kept, slowed, changed, stopped, fell, not a mover at home) as one stacked bar of shares.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

use super::plots::register_font;

/// The outcomes in the order the bars stack them, with their colours: kept green, the partial
/// losses in ambers, fell red, the skills that were no movers at home grey.
pub const OUTCOME_COLORS: [(&str, RGBColor); 6] = [
    ("kept", RGBColor(44, 160, 44)),
    ("slowed", RGBColor(188, 189, 34)),
    ("changed", RGBColor(255, 127, 14)),
    ("stopped", RGBColor(148, 103, 189)),
    ("fell", RGBColor(214, 39, 40)),
    ("not a mover", RGBColor(190, 190, 190)),
];

/// One bar: its label and the share of skills (mean over seeds) of each outcome of `OUTCOME_COLORS`.
pub struct OutcomeBar {
    pub label: String,
    pub shares: [f64; 6],
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, title: &str, bars: &[OutcomeBar]) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let n = bars.len();
    let longest = bars.iter().map(|b| b.label.chars().count()).max().unwrap_or(0) as u32;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(20 + 8 * longest)
        .build_cartesian_2d(0.0..145.0, (0..n.saturating_sub(1)).into_segmented())
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_label_formatter(&|x| if *x <= 100.0 { format!("{x:.0}") } else { String::new() })
        .x_desc("share of the run's skills (%, mean over seeds)")
        .y_labels(n)
        .y_label_formatter(&|segment| match segment {
            SegmentValue::CenterOf(row) => bars.get(n - 1 - row).map_or(String::new(), |b| b.label.clone()),
            _ => String::new(),
        })
        .label_style(("sans-serif", 14))
        .disable_y_mesh()
        .x_labels(8)
        .light_line_style(WHITE)
        .draw()
        .map_err(|e| e.to_string())?;
    for (k, (name, color)) in OUTCOME_COLORS.iter().enumerate() {
        // The first bar on top.
        let rectangles = bars.iter().enumerate().map(|(i, bar)| {
            let start: f64 = 100.0 * bar.shares[..k].iter().sum::<f64>();
            let end = start + 100.0 * bar.shares[k];
            let row = n - 1 - i;
            let mut bar = Rectangle::new(
                [(start, SegmentValue::Exact(row)), (end, SegmentValue::Exact(row + 1))],
                color.filled(),
            );
            bar.set_margin(5, 5, 0, 0);
            bar
        });
        chart
            .draw_series(rectangles)
            .map_err(|e| e.to_string())?
            .label(*name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], color.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// Writes `stem.png` and `stem.svg`: one stacked bar per entry of `bars`, top to bottom.
pub fn plot_transfer_outcomes(stem: &Path, title: &str, bars: &[OutcomeBar]) -> Result<(), String> {
    register_font();
    let height = 120 + 46 * bars.len() as u32;
    let png = stem.with_extension("png");
    draw(
        BitMapBackend::new(&png, (1000, height)).into_drawing_area(),
        title,
        bars,
    )
    .map_err(|e| format!("{}: {e}", png.display()))?;
    let svg = stem.with_extension("svg");
    draw(SVGBackend::new(&svg, (1000, height)).into_drawing_area(), title, bars)
        .map_err(|e| format!("{}: {e}", svg.display()))
}
