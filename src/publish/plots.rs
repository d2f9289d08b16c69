//! The figures: reward curves (paper Figs. 2 and 5) and the coverage samples (paper Fig. 3),
//! as PNG and SVG, one colour per variant kept across every figure.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

use crate::eval::DIMENSIONS;

/// DejaVu Sans, shipped with the project (assets/fonts, its licence beside it), so that
/// figures render the same on any machine.
const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Makes "sans-serif" the shipped DejaVu Sans for every plotters text (figures, frame labels).
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Ten colours that tell curves apart (matplotlib's tab10).
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The ablations' variants, each with its own colour of `PALETTE` in every figure.
const ABLATION_VARIANTS: [&str; 7] = ["sd1", "sd2", "sd3", "md", "mlp", "moe", "omoe"];

/// The objectives study's own variants, coloured after the ablations' (SD1 and MD keep theirs).
const OBJECTIVE_VARIANTS: [&str; 3] = ["md-balanced", "metra", "factorized"];

/// The colour of a variant: the ablations' variants keep theirs in every figure; any other
/// variant (a `compare` of one's own runs) takes the `index`-th of the palette.
pub fn variant_color(name: &str, index: usize) -> RGBColor {
    let coloured = ABLATION_VARIANTS.iter().chain(&OBJECTIVE_VARIANTS);
    match coloured.into_iter().position(|&v| v == name) {
        Some(i) => PALETTE[i],
        None => PALETTE[index % PALETTE.len()],
    }
}

/// A variant's name as the paper writes it (SD1, MD, MLP, MoE, OMoE), also after a folder
/// (`as-printed/SD1`); any other name as it is.
pub fn variant_label(name: &str) -> String {
    let (folder, variant) = name.rsplit_once('/').map_or(("", name), |(f, v)| (f, v));
    let label = match variant {
        "moe" => "MoE".to_string(),
        "omoe" => "OMoE".to_string(),
        "md-balanced" => "MD balanced".to_string(),
        "metra" => "METRA".to_string(),
        v if ABLATION_VARIANTS.contains(&v) => v.to_uppercase(),
        other => other.to_string(),
    };
    if folder.is_empty() {
        label
    } else {
        format!("{folder}/{label}")
    }
}

/// One variant's curve: the mean over seeds and a band (min … max over seeds).
#[derive(Debug, Clone)]
pub struct Curve {
    pub variant: String,
    /// How many seeds the mean and band are over: the legend says it.
    pub seeds: usize,
    pub x: Vec<f64>,
    pub mean: Vec<f64>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

impl Curve {
    /// Mean and min/max over seeds at each x present in every seed's series.
    pub fn over_seeds(variant: &str, seeds: &[Vec<(f64, f64)>]) -> Self {
        let mut curve = Curve {
            variant: variant.to_string(),
            seeds: seeds.len(),
            x: vec![],
            mean: vec![],
            lo: vec![],
            hi: vec![],
        };
        let Some(first) = seeds.first() else { return curve };
        for &(x, _) in first {
            let ys: Vec<f64> = seeds
                .iter()
                .filter_map(|s| s.iter().find(|(xi, _)| *xi == x).map(|&(_, y)| y))
                .collect();
            if ys.len() == seeds.len() {
                curve.x.push(x);
                curve.mean.push(ys.iter().sum::<f64>() / ys.len() as f64);
                curve.lo.push(ys.iter().cloned().fold(f64::INFINITY, f64::min));
                curve.hi.push(ys.iter().cloned().fold(f64::NEG_INFINITY, f64::max));
            }
        }
        curve
    }
}

/// A panel of curves with its title and axis labels.
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub curves: Vec<Curve>,
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

/// A curve's entry in its panel's legend.
fn legend_label(curve: &Curve) -> String {
    format!("{} (n = {})", variant_label(&curve.variant), curve.seeds)
}

/// The legend box's share of the width and height of a panel of `pixels` (14-px text after a
/// 20-px sample line, 20 px a row, with the margins and axis label areas of `draw_panels`),
/// a fifth larger than measured so that a curve just beside it stays clear.
fn legend_share(panel: &Panel, (width, height): (u32, u32)) -> (f64, f64) {
    let longest = panel
        .curves
        .iter()
        .map(|c| legend_label(c).chars().count())
        .max()
        .unwrap_or(0);
    let box_width = 40.0 + 8.0 * longest as f64;
    let box_height = 15.0 + 20.0 * panel.curves.len() as f64;
    let plot = |pixels: u32, taken: f64| (pixels as f64 - taken).max(1.0);
    (
        (1.2 * box_width / plot(width, 80.0)).min(1.0),
        (1.2 * box_height / plot(height, 100.0)).min(1.0),
    )
}

/// The corner of a panel where a legend box of `(width, height)` (shares of the plotting area)
/// hides the fewest points of its curves and bands, lower right on a tie.
fn emptiest_corner(
    panel: &Panel,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    (width, height): (f64, f64),
) -> SeriesLabelPosition {
    let hidden = |right: bool, upper: bool| {
        panel
            .curves
            .iter()
            .flat_map(|c| c.x.iter().zip(c.lo.iter().zip(&c.hi)))
            .filter(|&(&x, (&lo, &hi))| {
                let across = (x - x0) / (x1 - x0);
                let (bottom, top) = ((lo - y0) / (y1 - y0), (hi - y0) / (y1 - y0));
                let in_width = if right { across > 1.0 - width } else { across < width };
                let in_height = if upper { top > 1.0 - height } else { bottom < height };
                in_width && in_height
            })
            .count()
    };
    [
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::LowerLeft, false, false),
        (SeriesLabelPosition::UpperLeft, false, true),
    ]
    .into_iter()
    .min_by_key(|&(_, right, upper)| hidden(right, upper))
    .map(|(corner, ..)| corner)
    .expect("four corners")
}

fn draw_panels<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, panels: &[Panel]) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
        let (x0, x1) = range(panel.curves.iter().flat_map(|c| c.x.iter().copied()));
        let (y0, y1) = range(panel.curves.iter().flat_map(|c| c.lo.iter().chain(&c.hi).copied()));
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(&panel.x_label)
            .y_desc(&panel.y_label)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| e.to_string())?;
        for (index, curve) in panel.curves.iter().enumerate() {
            let color = variant_color(&curve.variant, index);
            let band: Vec<(f64, f64)> = curve
                .x
                .iter()
                .zip(&curve.hi)
                .map(|(&x, &y)| (x, y))
                .chain(curve.x.iter().zip(&curve.lo).rev().map(|(&x, &y)| (x, y)))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(band, color.mix(0.2))))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(LineSeries::new(
                    curve.x.iter().copied().zip(curve.mean.iter().copied()),
                    color.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?
                .label(legend_label(curve))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(emptiest_corner(
                panel,
                (x0, x1),
                (y0, y1),
                legend_share(panel, area.dim_in_pixel()),
            ))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

/// Writes `stem.png` and `stem.svg`.
pub fn plot_panels(stem: &Path, panels: &[Panel], size: (u32, u32)) -> Result<(), String> {
    register_font();
    let png = stem.with_extension("png");
    draw_panels(BitMapBackend::new(&png, size).into_drawing_area(), panels)
        .map_err(|e| format!("{}: {e}", png.display()))?;
    let svg = stem.with_extension("svg");
    draw_panels(SVGBackend::new(&svg, size).into_drawing_area(), panels).map_err(|e| format!("{}: {e}", svg.display()))
}

fn splitmix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// The paper's Fig. 3: each variant's normalized v, ω, g samples, one strip per dimension.
pub fn plot_coverage(stem: &Path, variants: &[(String, Vec<[f64; 9]>)]) -> Result<(), String> {
    register_font();
    let png = stem.with_extension("png");
    let size = (1000, 260 * variants.len().max(1) as u32);
    let root = BitMapBackend::new(&png, size).into_drawing_area();
    let err = |e: String| format!("{}: {e}", png.display());
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    for (index, (area, (name, samples))) in root
        .split_evenly((variants.len().max(1), 1))
        .iter()
        .zip(variants)
        .enumerate()
    {
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("{}: normalized samples of every skill", variant_label(name)),
                ("sans-serif", 18),
            )
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(-0.5f64..8.5f64, 0f64..1f64)
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_labels(9)
            .x_label_formatter(&|x| {
                DIMENSIONS
                    .get(x.round() as usize)
                    .map_or(String::new(), |d| d.to_string())
            })
            .y_desc("normalized value")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| err(e.to_string()))?;
        let color = variant_color(name, index);
        // A deterministic pseudo-random jitter spreads each dimension's samples across its strip.
        let stride = (samples.len() / 3000).max(1);
        let points = samples.iter().step_by(stride).enumerate().flat_map(|(i, s)| {
            (0..9).map(move |d| {
                let jitter = (splitmix((i * 9 + d) as u64) % 10_000) as f64 / 10_000.0 * 0.6 - 0.3;
                Circle::new((d as f64 + jitter, s[d]), 1, color.mix(0.35).filled())
            })
        });
        chart.draw_series(points).map_err(|e| err(e.to_string()))?;
    }
    root.present().map_err(|e| err(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variants_are_named_as_the_paper_writes_them_and_coloured_apart() {
        assert_eq!(variant_label("omoe"), "OMoE");
        assert_eq!(variant_label("sd1"), "SD1");
        assert_eq!(variant_label("as-printed/md"), "as-printed/MD");
        assert_eq!(variant_label("bf16"), "bf16");
        assert_eq!(
            variant_color("md", 5),
            variant_color("md", 0),
            "an ablation variant keeps its colour"
        );
        let others: Vec<RGBColor> = (0..6).map(|i| variant_color(&format!("run{i}"), i)).collect();
        for (i, a) in others.iter().enumerate() {
            assert!(others[i + 1..].iter().all(|b| b != a), "{others:?}");
        }
    }

    #[test]
    fn the_legend_goes_to_the_corner_that_hides_no_curve() {
        let curve = |ys: &[f64]| Curve {
            variant: "md".into(),
            seeds: 1,
            x: (0..ys.len()).map(|i| i as f64).collect(),
            mean: ys.to_vec(),
            lo: ys.to_vec(),
            hi: ys.to_vec(),
        };
        let panel = |curves| Panel {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            curves,
        };
        let corner = |p: &Panel| emptiest_corner(p, (0.0, 9.0), (0.0, 1.0), (0.4, 0.3));
        let free = panel(vec![curve(&[0.5; 10])]);
        assert_eq!(
            corner(&free),
            SeriesLabelPosition::LowerRight,
            "lower right while it is free"
        );
        // One curve rises to the top, another falls to the bottom: both right corners are taken.
        let rise = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.8, 0.9, 0.9, 0.9];
        let fall = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.2, 0.1, 0.1, 0.1];
        assert_eq!(corner(&panel(vec![curve(&fall)])), SeriesLabelPosition::UpperRight);
        assert_eq!(
            corner(&panel(vec![curve(&rise), curve(&fall)])),
            SeriesLabelPosition::LowerLeft
        );
    }
}
