//! The line figures' drawing, independent of the backend, so that the PNG and the SVG of a
//! figure are drawn by the same code: a figure of panels, each with bands, lines, markers,
//! a reference line and a legend column, and what every figure is written with.

use crate::error::{Error, Result};
use crate::io::{write_atomic, write_atomic_with};
use plotters::chart::{ChartBuilder, ChartContext};
use plotters::coord::Shift;
use plotters::coord::cartesian::Cartesian2d;
use plotters::coord::types::RangedCoordf64;
use plotters::drawing::{DrawingArea, DrawingAreaErrorKind, IntoDrawingArea};
use plotters::element::{Circle, Cross, PathElement, Polygon, Rectangle};
use plotters::prelude::{BitMapBackend, DrawingBackend, SVGBackend};
use plotters::series::{DashedLineSeries, LineSeries};
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{BLACK, Color, FontStyle, IntoFont, RGBColor, ShapeStyle, TextStyle, WHITE};
use plotters_backend::DrawingErrorKind;
use plotters_bitmap::BitMapBackendError;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The font family every text style of this module uses, and under which the embedded
/// DejaVu Sans is registered. It is also plotters' default family, so axis labels that are
/// not styled explicitly find the font as well.
pub const FONT_FAMILY: &str = "sans-serif";

/// Register the embedded DejaVu Sans (regular and bold) as [`FONT_FAMILY`] with plotters.
/// Runs once per process; later calls return the first call's outcome. Every plotting
/// function of this module calls it, so callers need not.
pub fn register_fonts() -> Result<()> {
    static REGISTERED: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            let fonts = [
                (FontStyle::Normal, dejavu::sans::regular()),
                (FontStyle::Bold, dejavu::sans::bold()),
            ];
            for (style, bytes) in fonts {
                plotters::style::register_font(FONT_FAMILY, style, bytes).map_err(|_| {
                    format!("the embedded DejaVu Sans ({}) is not a valid font", style.as_str())
                })?;
            }
            Ok(())
        })
        .clone()
        .map_err(Error::Other)
}

/// The PNG and SVG paths written for `out_stem`: `<stem>.png`, `<stem>.svg`.
pub fn figure_paths(out_stem: &Path) -> (PathBuf, PathBuf) {
    let name = out_stem.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    (out_stem.with_file_name(format!("{name}.png")), out_stem.with_file_name(format!("{name}.svg")))
}

/// Height of the caption strip below each panel, px.
pub(crate) const CAPTION_HEIGHT: u32 = 36;

/// Width of the legend column right of each chart, px.
const LEGEND_WIDTH: u32 = 230;

/// Most tick labels per axis.
const TICKS: usize = 10;

/// Opacity of a bootstrap band.
const BAND_ALPHA: f64 = 0.22;

/// A figure described independently of the backend, so the PNG and the SVG are drawn by
/// the same code.
pub(crate) struct Figure {
    pub(crate) title: String,
    pub(crate) size: (u32, u32),
    pub(crate) panels: Vec<Panel>,
}

/// One chart of a figure.
pub(crate) struct Panel {
    caption: String,
    x_label: String,
    y_label: String,
    pub(crate) bands: Vec<Band>,
    pub(crate) lines: Vec<Line>,
    pub(crate) markers: Vec<Markers>,
    /// A dashed horizontal reference line: (y, legend label).
    reference: Option<(f64, String)>,
    /// Thin vertical lines at these x, with one legend label (the trace's step boundaries).
    verticals: Option<(Vec<f64>, String)>,
}

/// A shaded interval: (x, lo, hi) per point.
pub(crate) struct Band {
    pub(crate) label: String,
    pub(crate) color: RGBColor,
    pub(crate) area: Vec<(f64, f64, f64)>,
}

/// A polyline, optionally with a dot on each point. An empty label keeps it out of the
/// legend.
pub(crate) struct Line {
    label: String,
    color: RGBColor,
    dots: bool,
    dashed: bool,
    points: Vec<(f64, f64)>,
}

/// Points without a line.
pub(crate) struct Markers {
    label: String,
    color: RGBColor,
    shape: Shape,
    points: Vec<(f64, f64)>,
}

#[derive(Clone, Copy)]
pub(crate) enum Shape {
    Dot,
    Cross,
}

pub(crate) type DrawResult<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

impl Line {
    pub(crate) fn plain(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Line { label: label.to_string(), color, dots: false, dashed: false, points }
    }

    pub(crate) fn with_dots(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Line { label: label.to_string(), color, dots: true, dashed: false, points }
    }

    /// A dashed line in `color`: a reference level of one series among several.
    pub(crate) fn dashed(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Line { label: label.to_string(), color, dots: false, dashed: true, points }
    }
}

impl Markers {
    pub(crate) fn new(label: &str, color: RGBColor, shape: Shape, points: Vec<(f64, f64)>) -> Self {
        Markers { label: label.to_string(), color, shape, points }
    }
}

impl Panel {
    pub(crate) fn new(caption: &str, x_label: &str, y_label: &str) -> Self {
        Panel {
            caption: caption.to_string(),
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            bands: Vec::new(),
            lines: Vec::new(),
            markers: Vec::new(),
            reference: None,
            verticals: None,
        }
    }

    /// Mark every x of `xs` with a thin vertical line, under one legend `label`.
    pub(crate) fn set_verticals(&mut self, xs: Vec<f64>, label: &str) {
        self.verticals = Some((xs, label.to_string()));
    }

    pub(crate) fn set_success_depth(&mut self, depth_mm: f64) {
        self.set_reference(depth_mm, &format!("success depth {depth_mm} mm"));
    }

    /// A dashed horizontal line at `y` (none if it is not finite), under `label`.
    pub(crate) fn set_reference(&mut self, y: f64, label: &str) {
        self.reference = y.is_finite().then(|| (y, label.to_string()));
    }

    /// Axis ranges covering every finite value, padded so points do not sit on the frame.
    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let mut xs = Vec::new();
        let mut ys = Vec::new();
        let mut add = |x: f64, y: f64| {
            if x.is_finite() && y.is_finite() {
                xs.push(x);
                ys.push(y);
            }
        };
        for line in &self.lines {
            line.points.iter().for_each(|&(x, y)| add(x, y));
        }
        for markers in &self.markers {
            markers.points.iter().for_each(|&(x, y)| add(x, y));
        }
        for band in &self.bands {
            for &(x, lo, hi) in &band.area {
                add(x, lo);
                add(x, hi);
            }
        }
        if let Some((y, _)) = self.reference {
            ys.push(y);
        }
        (padded(&xs, 0.03), padded(&ys, 0.08))
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let (width, height) = area.dim_in_pixel();
        let (upper, strip) = area.split_vertically(height.saturating_sub(CAPTION_HEIGHT));
        strip.draw_text(
            &self.caption,
            &text(20).pos(Pos::new(HPos::Center, VPos::Center)),
            (width as i32 / 2, CAPTION_HEIGHT as i32 / 2),
        )?;
        // The legend gets its own column beside the chart, so it never hides data.
        let (plot, legend_area) = upper.split_horizontally(width.saturating_sub(LEGEND_WIDTH));
        let ((x0, x1), (y0, y1)) = self.ranges();
        let x_tick = |v: &f64| tick(*v, x1 - x0);
        let y_tick = |v: &f64| tick(*v, y1 - y0);
        let mut chart = ChartBuilder::on(&plot)
            .margin_top(12)
            .margin_right(16)
            .x_label_area_size(48)
            .y_label_area_size(84)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_labels(TICKS)
            .y_labels(TICKS)
            .x_desc(self.x_label.as_str())
            .y_desc(self.y_label.as_str())
            .label_style(text(15))
            .axis_desc_style(text(17))
            .x_label_formatter(&x_tick)
            .y_label_formatter(&y_tick)
            .light_line_style(WHITE.mix(0.0))
            .bold_line_style(BLACK.mix(0.08))
            .draw()?;
        let mut legend = self.draw_series(&mut chart, (x0, x1), (y0, y1))?;
        legend.retain(|(label, _)| !label.is_empty());
        draw_legend(&legend_area, &legend)
    }

    /// The vertical lines, the bands, the reference line, the lines and the markers on
    /// `chart`, whose ranges are `x` and `y`, in that order; their legend entries.
    fn draw_series<DB: DrawingBackend>(
        &self,
        chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        (x0, x1): (f64, f64),
        (y0, y1): (f64, f64),
    ) -> std::result::Result<Vec<(&str, Swatch)>, DrawingAreaErrorKind<DB::ErrorType>> {
        let mut legend = Vec::new();
        if let Some((xs, label)) = &self.verticals {
            let style = vertical_style();
            let inside = xs.iter().copied().filter(|x| x.is_finite() && (x0..=x1).contains(x));
            chart.draw_series(inside.map(|x| PathElement::new([(x, y0), (x, y1)], style)))?;
            legend.push((label.as_str(), Swatch::Vertical));
        }
        for band in &self.bands {
            let inside: Vec<_> = band
                .area
                .iter()
                .copied()
                .filter(|&(x, lo, hi)| x.is_finite() && lo.is_finite() && hi.is_finite())
                .collect();
            let mut outline: Vec<(f64, f64)> = inside.iter().map(|&(x, _, hi)| (x, hi)).collect();
            outline.extend(inside.iter().rev().map(|&(x, lo, _)| (x, lo)));
            let fill = band.color.mix(BAND_ALPHA).filled();
            chart.draw_series(std::iter::once(Polygon::new(outline, fill)))?;
            legend.push((band.label.as_str(), Swatch::Fill(band.color)));
        }
        if let Some((y, label)) = &self.reference {
            chart.draw_series(DashedLineSeries::new(
                [(x0, *y), (x1, *y)],
                10,
                6,
                reference_style(),
            ))?;
            legend.push((label.as_str(), Swatch::Dashed));
        }
        for line in &self.lines {
            let points: Vec<_> = line
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            if line.dashed {
                let style = line.color.stroke_width(2);
                chart.draw_series(DashedLineSeries::new(points.iter().copied(), 10, 6, style))?;
                legend.push((line.label.as_str(), Swatch::DashedLine(line.color)));
                continue;
            }
            chart
                .draw_series(LineSeries::new(points.iter().copied(), line.color.stroke_width(2)))?;
            if line.dots {
                let fill = line.color.filled();
                chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, fill)))?;
            }
            legend.push((line.label.as_str(), Swatch::Line(line.color, line.dots)));
        }
        for markers in &self.markers {
            let points =
                markers.points.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite());
            match markers.shape {
                Shape::Dot => {
                    let fill = markers.color.filled();
                    chart.draw_series(points.map(|p| Circle::new(p, 4, fill)))?;
                }
                Shape::Cross => {
                    let stroke = markers.color.stroke_width(2);
                    chart.draw_series(points.map(|p| Cross::new(p, 6, stroke)))?;
                }
            }
            legend.push((markers.label.as_str(), Swatch::Marker(markers.color, markers.shape)));
        }
        Ok(legend)
    }
}

/// How a legend entry shows its series.
#[derive(Clone, Copy)]
enum Swatch {
    Fill(RGBColor),
    Dashed,
    DashedLine(RGBColor),
    Vertical,
    Line(RGBColor, bool),
    Marker(RGBColor, Shape),
}

fn vertical_style() -> ShapeStyle {
    ShapeStyle { color: BLACK.mix(0.3), filled: false, stroke_width: 1 }
}

fn reference_style() -> ShapeStyle {
    ShapeStyle { color: BLACK.mix(0.75), filled: false, stroke_width: 2 }
}

/// Legend entries top-down in their column, aligned with the top of the chart.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(&str, Swatch)],
) -> DrawResult<DB> {
    let label_style = text(15).pos(Pos::new(HPos::Left, VPos::Center));
    for (i, &(label, swatch)) in entries.iter().enumerate() {
        let y = 24 + 26 * i as i32;
        let (x0, x1) = (4, 32);
        match swatch {
            Swatch::Fill(color) => {
                area.draw(&Rectangle::new(
                    [(x0, y - 7), (x1, y + 7)],
                    color.mix(BAND_ALPHA).filled(),
                ))?;
            }
            Swatch::Dashed => {
                area.draw(&PathElement::new([(x0, y), (x0 + 11, y)], reference_style()))?;
                area.draw(&PathElement::new([(x0 + 17, y), (x1, y)], reference_style()))?;
            }
            Swatch::DashedLine(color) => {
                let style = color.stroke_width(2);
                area.draw(&PathElement::new([(x0, y), (x0 + 10, y)], style))?;
                area.draw(&PathElement::new([(x0 + 16, y), (x1, y)], style))?;
            }
            Swatch::Vertical => {
                let x = (x0 + x1) / 2;
                area.draw(&PathElement::new([(x, y - 9), (x, y + 9)], vertical_style()))?;
            }
            Swatch::Line(color, dots) => {
                area.draw(&PathElement::new([(x0, y), (x1, y)], color.stroke_width(2)))?;
                if dots {
                    area.draw(&Circle::new(((x0 + x1) / 2, y), 3, color.filled()))?;
                }
            }
            Swatch::Marker(color, Shape::Dot) => {
                area.draw(&Circle::new(((x0 + x1) / 2, y), 4, color.filled()))?;
            }
            Swatch::Marker(color, Shape::Cross) => {
                area.draw(&Cross::new(((x0 + x1) / 2, y), 6, color.stroke_width(2)))?;
            }
        }
        area.draw_text(label, &label_style, (x1 + 8, y))?;
    }
    Ok(())
}

/// What can be drawn to a PNG and an SVG of one size: the line figures and the heat maps.
pub(crate) trait Drawing {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;

    /// Write `<stem>.svg` then `<stem>.png`, each atomically; the PNG is renamed into place
    /// only after the SVG is, so a failure while drawing or writing the SVG leaves no new
    /// file.
    fn write(&self, out_stem: &Path) -> Result<()> {
        register_fonts()?;
        let (png, svg) = figure_paths(out_stem);
        let svg_text = self.render_svg(&svg)?;
        let png_bytes = self.render_png(&png)?;
        write_atomic_with(&png, |tmp| {
            std::fs::write(tmp, &png_bytes).map_err(|e| Error::io(&png, e))?;
            write_atomic(&svg, svg_text.as_bytes())
        })
    }

    fn render_svg(&self, svg: &Path) -> Result<String> {
        let mut buffer = String::new();
        {
            let root = SVGBackend::with_string(&mut buffer, self.size()).into_drawing_area();
            self.draw(&root).and_then(|()| root.present()).map_err(|e| drawing_error(svg, e))?;
        }
        Ok(buffer)
    }

    /// The PNG's bytes, drawn in memory and encoded there ([`crate::io::png_bytes`]), so
    /// that writing them is one checked write: plotters' own file writer drops the error
    /// of its last buffered flush, and a figure cut short on a full disk was renamed into
    /// place with exit 0. Errors name `png`, the file the caller asked for.
    fn render_png(&self, png: &Path) -> Result<Vec<u8>> {
        let (w, h) = self.size();
        let mut rgb = vec![0u8; w as usize * h as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
            self.draw(&root).and_then(|()| root.present()).map_err(|e| png_error(png, e))?;
        }
        crate::io::png_bytes(&rgb, (w, h)).map_err(|e| Error::io(png, e))
    }
}

impl Drawing for Figure {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        // ab_glyph places glyphs a little above the anchor plotters asks for, so the title
        // gets a top margin to stay inside the image.
        let body = root.margin(10, 0, 0, 0).titled(&self.title, text(28))?;
        let areas = body.margin(0, 8, 8, 8).split_evenly((self.panels.len().max(1), 1));
        for (panel, area) in self.panels.iter().zip(&areas) {
            panel.draw(area)?;
        }
        Ok(())
    }
}

/// The error of a PNG that could not be drawn or written: a failed write (a full disk, a
/// folder removed meanwhile) is the file and the OS error, as every other file's, not
/// plotters' `ImageError(IoError(Custom {…}))`, which is its error's debug form.
fn png_error(png: &Path, error: DrawingAreaErrorKind<BitMapBackendError>) -> Error {
    match error {
        DrawingAreaErrorKind::BackendError(DrawingErrorKind::DrawingError(backend)) => {
            match backend {
                BitMapBackendError::IOError(e) => Error::io(png, e),
                // image's own message of an I/O error is the OS error's.
                BitMapBackendError::ImageError(e) => Error::io(png, std::io::Error::other(e)),
                other => {
                    Error::Other(format!("{}: cannot draw the figure: {other:?}", png.display()))
                }
            }
        }
        other => drawing_error(png, other),
    }
}

pub(crate) fn drawing_error<E: std::error::Error + Send + Sync>(
    path: &Path,
    error: DrawingAreaErrorKind<E>,
) -> Error {
    Error::Other(format!("{}: cannot draw the figure: {error}", path.display()))
}

pub(crate) fn text(size: u32) -> TextStyle<'static> {
    (FONT_FAMILY, size).into_font().color(&BLACK)
}

/// Tick label for an axis spanning `span`. plotters puts at most [`TICKS`] ticks at steps
/// of 1, 2 or 5 × 10ⁿ, so a step is at least span / TICKS and needs no more decimals than
/// that bound; trailing zeros are then dropped (30, 2.5, 0.001).
pub(crate) fn tick(value: f64, span: f64) -> String {
    let finest = span.abs() / TICKS as f64;
    let decimals = if finest > 0.0 && finest.is_finite() {
        (-finest.log10().floor()).clamp(0.0, 12.0)
    } else {
        0.0
    };
    let s = format!("{:.*}", decimals as usize, value);
    let s = if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.') } else { &s };
    // "-0" from rounding a tiny negative value.
    if s == "-0" { "0".to_string() } else { s.to_string() }
}

/// [min, max] of `values` widened by `fraction` of the span on each side; a single value
/// gets ±1 (or ±5 % of its size if larger), no values give [0, 1].
pub(crate) fn padded(values: &[f64], fraction: f64) -> (f64, f64) {
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= f64::EPSILON * hi.abs().max(1.0) {
        let half = (0.05 * hi.abs()).max(1.0);
        return (lo - half, hi + half);
    }
    (lo - fraction * span, hi + fraction * span)
}
