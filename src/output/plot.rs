//! Plots of a run, like the paper's Figure 4.1: time on the x axis, one panel per variable
//! (or all in one), SVG or PNG through plotters, text in a bundled font.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// DejaVu Sans (Bitstream Vera license, assets/fonts/LICENSE): PNG text renders on a machine
/// with no fonts installed. SVG text names the family and needs no font file to be valid.
const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

#[derive(Debug, Clone, PartialEq)]
pub struct PlotOptions {
    pub title: String,
    /// All variables in one panel, with a legend, instead of a panel each.
    pub overlay: bool,
    pub width: u32,
    pub height: u32,
}

/// The series to draw: the time column and the named columns.
pub struct Curves<'a> {
    pub times: &'a [f64],
    pub names: Vec<&'a str>,
    /// `values[k]` is the k-th named column.
    pub values: Vec<Vec<f64>>,
}

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bundled font is valid; a failure here would show as missing text, not a crash.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// The default size: 1000 wide, 220 per panel (at least 400), or 1000x600 overlaid.
pub fn default_size(panels: usize, overlay: bool) -> (u32, u32) {
    if overlay {
        (1000, 600)
    } else {
        (1000, (220 * panels as u32).max(400))
    }
}

/// Draws `curves` into `path` (`.svg` or `.png`).
pub fn plot(curves: &Curves, path: &Path, options: &PlotOptions) -> Result<(), String> {
    if curves.names.is_empty() || curves.times.is_empty() {
        return Err("nothing to plot: no variables or no rows".into());
    }
    let panels = if options.overlay {
        1
    } else {
        curves.names.len()
    } as u32;
    if options.width < 120 || options.height < 80 * panels {
        return Err(format!(
            "a {}x{} figure is too small for {panels} panel(s): at least 120 wide and 80 high per panel",
            options.width, options.height
        ));
    }
    let all = curves
        .values
        .iter()
        .flatten()
        .copied()
        .chain(curves.times.iter().copied());
    let (lo, hi) = all
        .filter(|v| v.is_finite())
        .fold((0.0_f64, 0.0_f64), |(l, h), v| (l.min(v), h.max(v)));
    if !(hi - lo).is_finite() || hi.abs() > 1e300 || lo.abs() > 1e300 {
        return Err("the values are too large to plot (beyond 1e300)".into());
    }
    register_font();
    let size = (options.width, options.height);
    match format_of(path) {
        Some(Format::Svg) => draw(
            SVGBackend::new(path, size).into_drawing_area(),
            curves,
            options,
        ),
        Some(Format::Png) => draw(
            BitMapBackend::new(path, size).into_drawing_area(),
            curves,
            options,
        ),
        None => Err(format!(
            "{}: a plot is an .svg or a .png file",
            path.display()
        )),
    }
}

/// The formats a figure is drawn in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Svg,
    Png,
}

/// The format a figure's path asks for, by its extension (any case).
pub fn format_of(path: &Path) -> Option<Format> {
    let extension = path.extension()?.to_str()?.to_ascii_lowercase();
    match extension.as_str() {
        "svg" => Some(Format::Svg),
        "png" => Some(Format::Png),
        _ => None,
    }
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    curves: &Curves,
    options: &PlotOptions,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let fail = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(fail)?;
    let root = root
        .titled(&options.title, ("sans-serif", 22))
        .map_err(fail)?;
    let groups: Vec<Vec<usize>> = if options.overlay {
        vec![(0..curves.names.len()).collect()]
    } else {
        (0..curves.names.len()).map(|k| vec![k]).collect()
    };
    let panels = root.split_evenly((groups.len(), 1));
    let x_range = range(curves.times.iter().copied());
    for (i, (panel, group)) in panels.iter().zip(&groups).enumerate() {
        let y_range = range(group.iter().flat_map(|&k| curves.values[k].iter().copied()));
        let (x_span, y_span) = (x_range.end - x_range.start, y_range.end - y_range.start);
        let last = i + 1 == groups.len();
        let mut chart = ChartBuilder::on(panel)
            .margin(8)
            .x_label_area_size(if last { 36 } else { 18 })
            .y_label_area_size(72)
            .build_cartesian_2d(x_range.clone(), y_range)
            .map_err(fail)?;
        let x_tick = |x: &f64| tick(*x, x_span);
        let y_tick = |y: &f64| tick(*y, y_span);
        let mut mesh = chart.configure_mesh();
        mesh.label_style(("sans-serif", 13))
            .x_label_formatter(&x_tick)
            .y_label_formatter(&y_tick)
            .y_desc(if options.overlay {
                ""
            } else {
                curves.names[group[0]]
            });
        if last {
            mesh.x_desc("time");
        }
        mesh.draw().map_err(fail)?;
        for &k in group {
            let color = Palette99::pick(k).to_rgba();
            let points = curves
                .times
                .iter()
                .copied()
                .zip(curves.values[k].iter().copied());
            chart
                .draw_series(LineSeries::new(points, color.stroke_width(2)))
                .map_err(fail)?
                .label(curves.names[k])
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
        }
        // Top left: system-dynamics runs mostly start flat there.
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(fail)?;
    }
    root.present().map_err(fail)
}

/// A tick label: a few significant digits; a tick that is zero but for rounding (5.6e-17 on
/// an axis spanning 1) reads 0.
fn tick(x: f64, span: f64) -> String {
    if x.abs() <= 1e-9 * span {
        return "0".to_string();
    }
    super::analysis::significant(x)
}

/// An axis range around the data with a little room, also for flat or tiny series.
fn range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let span = hi - lo;
    let pad = if span > 1e-12 * lo.abs().max(hi.abs()) && span > 0.0 {
        span * 0.05
    } else {
        // Flat: a band around the value, wide enough for the ticks to say what it is.
        lo.abs().max(1.0) * 0.1
    };
    (lo - pad)..(hi + pad)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_pad_and_survive_flat_series() {
        assert_eq!(range([0.0, 10.0].into_iter()), -0.5..10.5);
        let flat = range([3.0, 3.0].into_iter());
        assert!(flat.start < 3.0 && flat.end > 3.0);
        assert_eq!(range([f64::NAN].into_iter()), 0.0..1.0);
    }
}
