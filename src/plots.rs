//! Charts for the reports: line and marker charts and bar charts, each written as PNG and SVG
//! with plotters. The font is DejaVu Sans embedded in the binary (src/assets, its licence
//! beside it), so a machine without fonts or fontconfig draws the same text.

use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::path::Path;
use std::sync::Once;

const FONT: &[u8] = include_bytes!("assets/DejaVuSans.ttf");
const SIZE: (u32, u32) = (900, 600);

/// Colours for series (cycles, runs), distinguishable in print; [`color`] cycles through them.
pub const PALETTE: [RGBColor; 12] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
    RGBColor(127, 127, 127),
    RGBColor(0, 0, 128),
    RGBColor(128, 0, 0),
];

/// The colour of series `k`.
pub fn color(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()]
}

/// One line (or marker set) of a chart.
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
    pub draw: Draw,
}

/// How a series is drawn.
#[derive(Clone, Copy, PartialEq)]
pub enum Draw {
    Line,
    /// Filled circles.
    Dots,
    /// Open circles: a second quantity of a series drawn as dots, in its colour.
    Rings,
}

impl Series {
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Series {
            name: name.into(),
            points,
            color,
            draw: Draw::Line,
        }
    }

    pub fn markers(name: impl Into<String>, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Series {
            draw: Draw::Dots,
            ..Series::line(name, points, color)
        }
    }

    pub fn rings(name: impl Into<String>, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Series {
            draw: Draw::Rings,
            ..Series::line(name, points, color)
        }
    }
}

pub struct Chart<'a> {
    pub title: &'a str,
    pub x: &'a str,
    pub y: &'a str,
    pub series: Vec<Series>,
    /// Logarithmic x axis (wall times).
    pub log_x: bool,
}

fn font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // the embedded font is valid: a failure here is a build defect, caught by the tests
        let _ = register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

fn range(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if log {
        return (lo / 1.5, hi * 1.5);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9 * hi.abs().max(1.0));
    (lo - pad, hi + pad)
}

fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("plot: {e:?}")
}

fn draw_lines<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    c: &Chart,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let xs = range(
        c.series.iter().flat_map(|s| s.points.iter().map(|p| p.0)),
        c.log_x,
    );
    let ys = range(
        c.series.iter().flat_map(|s| s.points.iter().map(|p| p.1)),
        false,
    );
    let mut b = ChartBuilder::on(&root);
    b.caption(c.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70);
    macro_rules! body {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(c.x)
                .y_desc(c.y)
                .label_style(("sans-serif", 15))
                .draw()
                .map_err(err)?;
            for s in &c.series {
                let color = s.color;
                let style = ShapeStyle::from(&color).stroke_width(2);
                let ann = match s.draw {
                    Draw::Dots => chart
                        .draw_series(s.points.iter().map(|p| Circle::new(*p, 5, color.filled())))
                        .map_err(err)?,
                    Draw::Rings => chart
                        .draw_series(s.points.iter().map(|p| Circle::new(*p, 6, style)))
                        .map_err(err)?,
                    Draw::Line => chart
                        .draw_series(LineSeries::new(s.points.iter().cloned(), style))
                        .map_err(err)?,
                };
                if !s.name.is_empty() {
                    ann.label(s.name.clone()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(3))
                    });
                }
            }
            // upper left: empty in loops (F < 0 at u < 0), rising histories and the Pareto plot
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .draw()
                .map_err(err)?;
        }};
    }
    if c.log_x {
        body!(b
            .build_cartesian_2d((xs.0..xs.1).log_scale(), ys.0..ys.1)
            .map_err(err)?);
    } else {
        body!(b.build_cartesian_2d(xs.0..xs.1, ys.0..ys.1).map_err(err)?);
    }
    root.present().map_err(err)
}

type Area<'a, DB> = DrawingArea<DB, plotters::coord::Shift>;

/// Draw `item` into `stem.png` and `stem.svg` with the same drawing function.
fn png_and_svg<T>(
    stem: &Path,
    item: &T,
    png: impl Fn(Area<BitMapBackend>, &T) -> Result<(), String>,
    svg: impl Fn(Area<SVGBackend>, &T) -> Result<(), String>,
) -> Result<(), String> {
    font();
    png(
        BitMapBackend::new(&stem.with_extension("png"), SIZE).into_drawing_area(),
        item,
    )?;
    svg(
        SVGBackend::new(&stem.with_extension("svg"), SIZE).into_drawing_area(),
        item,
    )
}

/// Write `c` as `stem.png` and `stem.svg`.
pub fn lines(stem: &Path, c: &Chart) -> Result<(), String> {
    png_and_svg(stem, c, |a, c| draw_lines(a, c), |a, c| draw_lines(a, c))
}

/// Grouped bars: one group per label, one bar per series value.
pub struct Bars<'a> {
    pub title: &'a str,
    pub y: &'a str,
    pub labels: Vec<String>,
    /// (series name, colour, one value per label)
    pub groups: Vec<(String, RGBColor, Vec<f64>)>,
}

fn draw_bars<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    b: &Bars,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let n = b.labels.len();
    let k = b.groups.len().max(1);
    let top = b
        .groups
        .iter()
        .flat_map(|g| g.2.iter().cloned())
        .fold(0.0, f64::max)
        * 1.1;
    let labels = b.labels.clone();
    let mut chart = ChartBuilder::on(&root)
        .caption(b.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        // bar i is centred on x = i, where the mesh puts its labelled tick
        .build_cartesian_2d(-0.5..n as f64 - 0.5, 0.0..top.max(1e-12))
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < labels.len() {
                labels[i as usize].clone()
            } else {
                String::new()
            }
        })
        .y_desc(b.y)
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(err)?;
    let w = 0.8 / k as f64;
    for (gi, (name, color, values)) in b.groups.iter().enumerate() {
        let color = *color;
        chart
            .draw_series(values.iter().enumerate().map(|(i, v)| {
                let x0 = i as f64 - 0.4 + gi as f64 * w;
                Rectangle::new([(x0, 0.0), (x0 + w, *v)], color.filled())
            }))
            .map_err(err)?
            .label(name.clone())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], color.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

/// Write `b` as `stem.png` and `stem.svg`.
pub fn bars(stem: &Path, b: &Bars) -> Result<(), String> {
    png_and_svg(stem, b, |a, b| draw_bars(a, b), |a, b| draw_bars(a, b))
}
