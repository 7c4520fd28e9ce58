//! The paper's figures, drawn with plotters: per-episode results (Figs 7, 8, 9, 12), their
//! mean across seeds with a bootstrap band, the force and depth trajectory of one episode,
//! and the gravity-compensation check (Fig. 11).
//!
//! Every figure is written twice, `<stem>.png` and `<stem>.svg`: the suffix is appended to
//! the whole file name of `out_stem`, so a stem such as `figs/fig9.sarsa` keeps its dot.
//! The folder must exist (see [`crate::io::create_dir_all`]). Both files are drawn to
//! temporary siblings ([`crate::io::TEMP_PREFIX`]) and renamed into place, the SVG first and
//! the PNG only after it, so a failure while drawing or writing leaves neither a partial
//! file, nor a temporary one, nor a lone new file (a previous pair, if any, stays).
//!
//! Text is rendered with the DejaVu Sans font embedded in the binary (crate `dejavu`),
//! registered with plotters as the `sans-serif` family, so figures render the same on a
//! machine without any system fonts. In the SVG the text stays text, with
//! `font-family="sans-serif"`.

use crate::error::{Error, Result};
use crate::experiment::record::{EpisodeRecord, StepRecord};
use crate::io::{write_atomic, write_atomic_with};
use crate::report::stats::bootstrap_mean_band;
use plotters::chart::ChartBuilder;
use plotters::coord::Shift;
use plotters::drawing::{DrawingArea, DrawingAreaErrorKind, IntoDrawingArea};
use plotters::element::{Circle, Cross, PathElement, Polygon, Rectangle};
use plotters::prelude::{BitMapBackend, DrawingBackend, SVGBackend};
use plotters::series::{DashedLineSeries, LineSeries};
use plotters::style::full_palette::{BLUE_700, GREEN_700, GREY_500, ORANGE_800};
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{
    BLACK, Color, FontStyle, IntoFont, RED, RGBColor, ShapeStyle, TextStyle, WHITE,
};
use rand::Rng;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The font family every text style of this module uses, and under which the embedded
/// DejaVu Sans is registered. It is also plotters' default family, so axis labels that are
/// not styled explicitly find the font as well.
pub const FONT_FAMILY: &str = "sans-serif";

/// Pixel size of the three-panel figures ([`episode_figure`], [`aggregate_figure`]).
pub const EPISODE_FIGURE_SIZE: (u32, u32) = (1200, 1000);

/// Pixel size of the two-panel figures ([`trajectory_figure`], [`calibration_figure`]).
pub const TWO_PANEL_FIGURE_SIZE: (u32, u32) = (1200, 800);

/// The success depth drawn in the depth panels by the functions that do not take one:
/// docs/model.md §1, h > 30 mm. Use the `*_with_success_depth` variants for other task configs.
pub const SUCCESS_DEPTH_MM: f64 = 30.0;

/// Bootstrap resamples per episode index of the band in [`aggregate_figure`].
pub const BAND_RESAMPLES: usize = 2000;

/// Confidence of the band in [`aggregate_figure`].
pub const BAND_CONFIDENCE: f64 = 0.95;

/// Height of the caption strip below each panel, px.
const CAPTION_HEIGHT: u32 = 36;

/// Width of the legend column right of each chart, px.
const LEGEND_WIDTH: u32 = 230;

/// Most tick labels per axis.
const TICKS: usize = 10;

/// Opacity of a bootstrap band.
const BAND_ALPHA: f64 = 0.22;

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

/// The paper's Figs 7, 8, 9 and 12: three stacked panels against episode, (a) cumulative
/// reward, (b) adjustment steps, (c) insertion depth in mm with the 30 mm success depth
/// dashed. Failed episodes are red crosses, successful ones blue dots. Writes
/// `<out_stem>.png` (1200 × 1000 px) and `<out_stem>.svg`.
pub fn episode_figure(records: &[EpisodeRecord], title: &str, out_stem: &Path) -> Result<()> {
    episode_figure_with_success_depth(records, title, out_stem, SUCCESS_DEPTH_MM)
}

/// [`episode_figure`] with the success depth line at `success_depth_mm` (none if it is
/// not finite).
pub fn episode_figure_with_success_depth(
    records: &[EpisodeRecord],
    title: &str,
    out_stem: &Path,
    success_depth_mm: f64,
) -> Result<()> {
    let quantity = |value: fn(&EpisodeRecord) -> f64| {
        let all: Vec<(f64, f64)> = records.iter().map(|r| (r.episode as f64, value(r))).collect();
        let pick = |ok: bool| {
            records
                .iter()
                .filter(|r| r.success == ok)
                .map(|r| (r.episode as f64, value(r)))
                .collect()
        };
        (all, pick(true), pick(false))
    };
    let panel = |caption: &str, y_label: &str, value: fn(&EpisodeRecord) -> f64| {
        let (all, succeeded, failed) = quantity(value);
        let mut panel = Panel::new(caption, "Episode", y_label);
        panel.lines.push(Line::plain("", GREY_500, all));
        panel.markers.push(Markers::new("successful episode", BLUE_700, Shape::Dot, succeeded));
        panel.markers.push(Markers::new("failed episode", RED, Shape::Cross, failed));
        panel
    };
    write_episode_panels(title, out_stem, success_depth_mm, panel)
}

/// The paper's three per-episode panels (Figs 7, 8, 9, 12) — (a) cumulative reward, (b)
/// adjustment steps, (c) insertion depth with the success depth — each drawn by `panel`
/// from its caption, axis label and quantity, in that order.
fn write_episode_panels(
    title: &str,
    out_stem: &Path,
    success_depth_mm: f64,
    mut panel: impl FnMut(&str, &str, fn(&EpisodeRecord) -> f64) -> Panel,
) -> Result<()> {
    let reward = panel("(a) Cumulative reward in each episode", "Cumulative reward", |r| r.reward);
    let steps =
        panel("(b) Adjustment steps in each episode", "Adjustment steps", |r| r.steps as f64);
    let mut depth =
        panel("(c) Insertion depth in each episode", "Insertion depth (mm)", |r| r.depth_mm);
    depth.set_success_depth(success_depth_mm);
    let figure = Figure {
        title: title.to_string(),
        size: EPISODE_FIGURE_SIZE,
        panels: vec![reward, steps, depth],
    };
    figure.write(out_stem)
}

/// The three panels of [`episode_figure`] for several runs (one per seed): the mean over
/// the runs per episode with its 95 % percentile bootstrap interval shaded
/// ([`BAND_RESAMPLES`] resamples, indices drawn from `rng`). Runs are aligned by position:
/// the i-th record of every run is episode i + 1; runs of unequal length are averaged over
/// the runs that reached an episode. Writes `<out_stem>.png` (1200 × 1000 px) and `.svg`.
pub fn aggregate_figure<R: Rng + ?Sized>(
    runs: &[Vec<EpisodeRecord>],
    title: &str,
    out_stem: &Path,
    rng: &mut R,
) -> Result<()> {
    aggregate_figure_with_success_depth(runs, title, out_stem, SUCCESS_DEPTH_MM, rng)
}

/// [`aggregate_figure`] with the success depth line at `success_depth_mm` (none if it is
/// not finite).
pub fn aggregate_figure_with_success_depth<R: Rng + ?Sized>(
    runs: &[Vec<EpisodeRecord>],
    title: &str,
    out_stem: &Path,
    success_depth_mm: f64,
    rng: &mut R,
) -> Result<()> {
    let seeds = runs.len();
    let panel = |caption: &str, y_label: &str, value: fn(&EpisodeRecord) -> f64| {
        let series: Vec<Vec<f64>> =
            runs.iter().map(|run| run.iter().map(value).collect()).collect();
        let band = bootstrap_mean_band(&series, BAND_RESAMPLES, BAND_CONFIDENCE, rng);
        let x = |i: usize| (i + 1) as f64;
        let mean = band.iter().enumerate().map(|(i, &(m, _, _))| (x(i), m)).collect();
        let area = band.iter().enumerate().map(|(i, &(_, lo, hi))| (x(i), lo, hi)).collect();
        let mut panel = Panel::new(caption, "Episode", y_label);
        panel.bands.push(Band { label: "95 % bootstrap interval".into(), color: BLUE_700, area });
        panel.lines.push(Line::with_dots(&format!("mean of {seeds} seeds"), BLUE_700, mean));
        panel
    };
    write_episode_panels(title, out_stem, success_depth_mm, panel)
}

/// One episode step by step: (a) the compensated contact force Fx, Fy, Fz and its
/// magnitude |F| in N, (b) the insertion depth in mm with the success depth dashed, both
/// against adjustment step. `steps` should hold one episode; if it holds several, only the
/// episode of the first record is drawn. Writes `<out_stem>.png` (1200 × 800 px) and `.svg`.
pub fn trajectory_figure(steps: &[StepRecord], title: &str, out_stem: &Path) -> Result<()> {
    trajectory_figure_with_success_depth(steps, title, out_stem, SUCCESS_DEPTH_MM)
}

/// [`trajectory_figure`] with the success depth line at `success_depth_mm` (none if it is
/// not finite).
pub fn trajectory_figure_with_success_depth(
    steps: &[StepRecord],
    title: &str,
    out_stem: &Path,
    success_depth_mm: f64,
) -> Result<()> {
    let episode = steps.first().map(|s| s.episode);
    let steps: Vec<&StepRecord> = steps.iter().filter(|s| Some(s.episode) == episode).collect();
    let series = |value: fn(&StepRecord) -> f64| -> Vec<(f64, f64)> {
        steps.iter().map(|s| (s.step as f64, value(s))).collect()
    };
    let mut force = Panel::new(
        "(a) Contact force in each adjustment step",
        "Adjustment step",
        "Contact force (N)",
    );
    force.lines = vec![
        Line::with_dots("Fx", RED, series(|s| s.fx)),
        Line::with_dots("Fy", GREEN_700, series(|s| s.fy)),
        Line::with_dots("Fz", BLUE_700, series(|s| s.fz)),
        Line::with_dots("|F|", BLACK, series(|s| (s.fx * s.fx + s.fy * s.fy + s.fz * s.fz).sqrt())),
    ];
    let mut depth = Panel::new(
        "(b) Insertion depth in each adjustment step",
        "Adjustment step",
        "Insertion depth (mm)",
    );
    depth.lines.push(Line::with_dots("depth", ORANGE_800, series(|s| s.depth_mm)));
    depth.set_success_depth(success_depth_mm);
    let figure = Figure {
        title: title.to_string(),
        size: TWO_PANEL_FIGURE_SIZE,
        panels: vec![force, depth],
    };
    figure.write(out_stem)
}

/// The stiffness an action label of `steps.csv` sets: [K1, K2, K3] from `k` (one stiffness
/// on every axis) or `k1;k2;k3`; `None` for a position-control label (`x+0.5`).
pub fn stiffness_of_label(label: &str) -> Option<[f64; 3]> {
    let parts: Vec<f64> = label
        .split(';')
        .map(|p| p.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .ok()?;
    match parts.as_slice() {
        [k] => Some([*k; 3]),
        [a, b, c] => Some([*a, *b, *c]),
        _ => None,
    }
}

/// What a learner learned: the stiffness it applies against the depth at which it chose it,
/// over the greedy episodes of `steps` (an evaluation's `steps.csv`), one panel per
/// stiffness K1 (x, y), K2 (z), K3 (rotation). `schedule`, when given, is drawn as a line:
/// SARSA's greedy stiffness per depth bin, as (depth, K) corners of a step function.
/// Writes `<out_stem>.png` (1200 × 1000 px) and `.svg`.
pub fn schedule_figure(
    steps: &[StepRecord],
    schedule: Option<&[(f64, f64)]>,
    title: &str,
    out_stem: &Path,
) -> Result<()> {
    // The action of step k was chosen at the depth the previous step ended at (the start
    // pose, near 0 mm, for the first step).
    let mut chosen: [Vec<(f64, f64)>; 3] = Default::default();
    let mut previous: Option<&StepRecord> = None;
    for s in steps {
        let depth = match previous {
            Some(p) if p.episode == s.episode => p.depth_mm,
            _ => 0.0,
        };
        if let Some(k) = stiffness_of_label(&s.action) {
            for (i, v) in k.iter().enumerate() {
                chosen[i].push((depth, *v));
            }
        }
        previous = Some(s);
    }
    let names = [
        "(a) K1, translation x and y (N/mm)",
        "(b) K2, translation z (N/mm)",
        "(c) K3, rotation about x and y (N·m/rad)",
    ];
    let panels = names
        .iter()
        .zip(chosen)
        .map(|(name, points)| {
            let mut panel = Panel::new(name, "Insertion depth when chosen (mm)", "Stiffness");
            panel.markers.push(Markers::new("greedy action", BLUE_700, Shape::Dot, points));
            if let Some(corners) = schedule {
                panel.lines.push(Line::plain(
                    "greedy stiffness per depth bin",
                    ORANGE_800,
                    corners.to_vec(),
                ));
            }
            panel
        })
        .collect();
    let figure = Figure { title: title.to_string(), size: EPISODE_FIGURE_SIZE, panels };
    figure.write(out_stem)
}

/// The paper's Fig. 11: (a) the uncompensated sensor force Fx, Fy, Fz per free-space
/// sample, (b) the same samples after gravity compensation, in N, against sample number
/// (from 1). Writes `<out_stem>.png` (1200 × 800 px) and `.svg`.
pub fn calibration_figure(
    raw: &[[f64; 3]],
    compensated: &[[f64; 3]],
    title: &str,
    out_stem: &Path,
) -> Result<()> {
    let components = |samples: &[[f64; 3]]| {
        let axis = |k: usize| -> Vec<(f64, f64)> {
            samples.iter().enumerate().map(|(i, f)| ((i + 1) as f64, f[k])).collect()
        };
        vec![
            Line::with_dots("Fx", RED, axis(0)),
            Line::with_dots("Fy", GREEN_700, axis(1)),
            Line::with_dots("Fz", BLUE_700, axis(2)),
        ]
    };
    let mut before = Panel::new("(a) Uncompensated force data", "Sample", "Force (N)");
    before.lines = components(raw);
    let mut after = Panel::new("(b) Compensated force data", "Sample", "Force (N)");
    after.lines = components(compensated);
    let figure = Figure {
        title: title.to_string(),
        size: TWO_PANEL_FIGURE_SIZE,
        panels: vec![before, after],
    };
    figure.write(out_stem)
}

/// A figure described independently of the backend, so the PNG and the SVG are drawn by
/// the same code.
struct Figure {
    title: String,
    size: (u32, u32),
    panels: Vec<Panel>,
}

/// One chart of a figure.
struct Panel {
    caption: String,
    x_label: String,
    y_label: String,
    bands: Vec<Band>,
    lines: Vec<Line>,
    markers: Vec<Markers>,
    /// A dashed horizontal reference line: (y, legend label).
    reference: Option<(f64, String)>,
}

/// A shaded interval: (x, lo, hi) per point.
struct Band {
    label: String,
    color: RGBColor,
    area: Vec<(f64, f64, f64)>,
}

/// A polyline, optionally with a dot on each point. An empty label keeps it out of the
/// legend.
struct Line {
    label: String,
    color: RGBColor,
    dots: bool,
    points: Vec<(f64, f64)>,
}

/// Points without a line.
struct Markers {
    label: String,
    color: RGBColor,
    shape: Shape,
    points: Vec<(f64, f64)>,
}

#[derive(Clone, Copy)]
enum Shape {
    Dot,
    Cross,
}

type DrawResult<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

impl Line {
    fn plain(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Line { label: label.to_string(), color, dots: false, points }
    }

    fn with_dots(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Line { label: label.to_string(), color, dots: true, points }
    }
}

impl Markers {
    fn new(label: &str, color: RGBColor, shape: Shape, points: Vec<(f64, f64)>) -> Self {
        Markers { label: label.to_string(), color, shape, points }
    }
}

impl Panel {
    fn new(caption: &str, x_label: &str, y_label: &str) -> Self {
        Panel {
            caption: caption.to_string(),
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            bands: Vec::new(),
            lines: Vec::new(),
            markers: Vec::new(),
            reference: None,
        }
    }

    fn set_success_depth(&mut self, depth_mm: f64) {
        self.reference =
            depth_mm.is_finite().then(|| (depth_mm, format!("success depth {depth_mm} mm")));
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

        let mut legend = Vec::new();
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
        legend.retain(|(label, _)| !label.is_empty());
        draw_legend(&legend_area, &legend)
    }
}

/// How a legend entry shows its series.
#[derive(Clone, Copy)]
enum Swatch {
    Fill(RGBColor),
    Dashed,
    Line(RGBColor, bool),
    Marker(RGBColor, Shape),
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
trait Drawing {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;

    /// Write `<stem>.svg` then `<stem>.png`, each atomically; the PNG is renamed into place
    /// only after the SVG is, so a failure while drawing or writing the SVG leaves no new
    /// file.
    fn write(&self, out_stem: &Path) -> Result<()> {
        register_fonts()?;
        let (png, svg) = figure_paths(out_stem);
        let svg_text = self.render_svg(&svg)?;
        write_atomic_with(&png, |tmp| {
            self.render_png(tmp, &png)?;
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

    /// Draw the PNG to `tmp`, whose name ends with `png`'s (the bitmap encoder picks the
    /// format from the extension). Errors name `png`, the file the caller asked for.
    fn render_png(&self, tmp: &Path, png: &Path) -> Result<()> {
        let root = BitMapBackend::new(tmp, self.size()).into_drawing_area();
        self.draw(&root).and_then(|()| root.present()).map_err(|e| drawing_error(png, e))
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

/// One cell of a heat map: its value and the text written in it.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatCell {
    /// The value that sets the colour (NaN: no data, drawn grey).
    pub value: f64,
    /// Text drawn in the cell.
    pub label: String,
    /// Outlined in red: a cell whose constant fails in some episodes.
    pub flagged: bool,
}

/// One panel of a heat map: `cells[row][column]`, rows bottom to top.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatPanel {
    /// Caption below the panel.
    pub caption: String,
    /// The cells, `cells[row][column]`.
    pub cells: Vec<Vec<HeatCell>>,
}

/// Heat maps side by side on a shared colour scale.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatMap {
    /// Figure title.
    pub title: String,
    /// Label of the columns' axis and the column tick labels.
    pub x_label: String,
    /// Column tick labels.
    pub x_ticks: Vec<String>,
    /// Label of the rows' axis.
    pub y_label: String,
    /// Row tick labels, bottom to top.
    pub y_ticks: Vec<String>,
    /// The panels, left to right.
    pub panels: Vec<HeatPanel>,
    /// What the colour shows, for the legend.
    pub scale_label: String,
}

/// Width of one heat-map panel, px.
const HEAT_PANEL_WIDTH: u32 = 420;

impl Drawing for HeatMap {
    fn size(&self) -> (u32, u32) {
        (HEAT_PANEL_WIDTH * self.panels.len().max(1) as u32 + 40, 560)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let body = root.margin(10, 0, 0, 0).titled(&self.title, text(24))?;
        let (body, scale_strip) = body.split_vertically(body.dim_in_pixel().1.saturating_sub(50));
        let values: Vec<f64> = self
            .panels
            .iter()
            .flat_map(|p| p.cells.iter().flatten().map(|c| c.value))
            .filter(|v| v.is_finite())
            .collect();
        let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let colour = |v: f64| heat_colour(if hi > lo { (v - lo) / (hi - lo) } else { 1.0 });
        let areas = body.margin(0, 8, 8, 8).split_evenly((1, self.panels.len().max(1)));
        let columns = self.x_ticks.len();
        let rows = self.y_ticks.len();
        for (panel, area) in self.panels.iter().zip(&areas) {
            let (width, height) = area.dim_in_pixel();
            let (upper, strip) = area.split_vertically(height.saturating_sub(CAPTION_HEIGHT));
            strip.draw_text(
                &panel.caption,
                &text(18).pos(Pos::new(HPos::Center, VPos::Center)),
                (width as i32 / 2, CAPTION_HEIGHT as i32 / 2),
            )?;
            let mut chart = ChartBuilder::on(&upper)
                .margin(6)
                .x_label_area_size(44)
                .y_label_area_size(52)
                .build_cartesian_2d(0.0..columns as f64, 0.0..rows as f64)?;
            let xt = self.x_ticks.clone();
            let yt = self.y_ticks.clone();
            chart
                .configure_mesh()
                .disable_mesh()
                .x_labels(columns * 2 + 1)
                .y_labels(rows * 2 + 1)
                .x_label_formatter(&|x| tick_at(&xt, *x))
                .y_label_formatter(&|y| tick_at(&yt, *y))
                .x_desc(self.x_label.as_str())
                .y_desc(self.y_label.as_str())
                .label_style(text(14))
                .axis_desc_style(text(16))
                .draw()?;
            for (r, row) in panel.cells.iter().enumerate() {
                for (c, cell) in row.iter().enumerate() {
                    let (x0, y0) = (c as f64, r as f64);
                    let fill = if cell.value.is_finite() { colour(cell.value) } else { GREY_500 };
                    chart.draw_series(std::iter::once(Rectangle::new(
                        [(x0, y0), (x0 + 1.0, y0 + 1.0)],
                        fill.filled(),
                    )))?;
                    let edge =
                        if cell.flagged { RED.stroke_width(3) } else { WHITE.stroke_width(1) };
                    chart.draw_series(std::iter::once(Rectangle::new(
                        [(x0 + 0.03, y0 + 0.03), (x0 + 0.97, y0 + 0.97)],
                        edge,
                    )))?;
                    for (i, line) in cell.label.lines().enumerate() {
                        let centre = chart.backend_coord(&(x0 + 0.5, y0 + 0.5));
                        upper.draw_text(
                            line,
                            &text(13).pos(Pos::new(HPos::Center, VPos::Center)),
                            (
                                centre.0 - upper.get_base_pixel().0,
                                centre.1 - upper.get_base_pixel().1 - 8 + 16 * i as i32,
                            ),
                        )?;
                    }
                }
            }
        }
        // The colour scale: worst (left) to best (right).
        let (w, _) = scale_strip.dim_in_pixel();
        let n = 40;
        let x0 = w as i32 / 4;
        let span = w as i32 / 2;
        for i in 0..n {
            let a = x0 + span * i / n;
            let b = x0 + span * (i + 1) / n;
            scale_strip.draw(&Rectangle::new(
                [(a, 8), (b, 24)],
                heat_colour(i as f64 / (n - 1) as f64).filled(),
            ))?;
        }
        let style = text(14).pos(Pos::new(HPos::Right, VPos::Center));
        scale_strip.draw_text(&format!("{lo:.2}"), &style, (x0 - 6, 16))?;
        let style = text(14).pos(Pos::new(HPos::Left, VPos::Center));
        scale_strip.draw_text(
            &format!("{hi:.2}   {}; red outline: some episodes fail", self.scale_label),
            &style,
            (x0 + span + 6, 16),
        )?;
        Ok(())
    }
}

/// The tick label of the category whose centre is at `x` (i + 0.5), none elsewhere.
fn tick_at(ticks: &[String], x: f64) -> String {
    let i = x - 0.5;
    if (i - i.round()).abs() < 1e-6 && i >= -1e-6 {
        ticks.get(i.round() as usize).cloned().unwrap_or_default()
    } else {
        String::new()
    }
}

/// A perceptually ordered colour ramp, dark purple (0) through teal to yellow (1), after
/// matplotlib's viridis.
fn heat_colour(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 5] =
        [(68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37)];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let x = t * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * f).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Write a heat map as `<out_stem>.png` and `<out_stem>.svg`.
pub fn heat_map_figure(map: &HeatMap, out_stem: &Path) -> Result<()> {
    map.write(out_stem)
}

fn drawing_error<E: std::error::Error + Send + Sync>(
    path: &Path,
    error: DrawingAreaErrorKind<E>,
) -> Error {
    Error::Other(format!("{}: cannot draw the figure: {error}", path.display()))
}

fn text(size: u32) -> TextStyle<'static> {
    (FONT_FAMILY, size).into_font().color(&BLACK)
}

/// Tick label for an axis spanning `span`. plotters puts at most [`TICKS`] ticks at steps
/// of 1, 2 or 5 × 10ⁿ, so a step is at least span / TICKS and needs no more decimals than
/// that bound; trailing zeros are then dropped (30, 2.5, 0.001).
fn tick(value: f64, span: f64) -> String {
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
fn padded(values: &[f64], fraction: f64) -> (f64, f64) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::Outcome;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn episodes(n: usize, shift: f64) -> Vec<EpisodeRecord> {
        (1..=n)
            .map(|e| {
                let success = e % 7 != 3;
                EpisodeRecord {
                    episode: e,
                    reward: -10.0 / e as f64 - shift,
                    steps: 20usize.saturating_sub(e) + 7,
                    depth_mm: if success { 30.5 + shift } else { 12.0 + e as f64 * 0.3 },
                    success,
                    max_force_n: 5.0,
                    outcome: if success { Outcome::Success } else { Outcome::ForceLimit },
                }
            })
            .collect()
    }

    fn steps_of_one_episode() -> Vec<StepRecord> {
        (1..=8)
            .map(|k| StepRecord {
                episode: 4,
                step: k,
                depth_mm: 4.0 * k as f64,
                fx: (k as f64).sin() * 3.0,
                fy: -1.0 + 0.2 * k as f64,
                fz: -5.0 + 0.5 * k as f64,
                mx: 0.0,
                my: 0.0,
                theta_x_deg: 0.0,
                theta_y_deg: 0.0,
                action: "1".into(),
                reward: -0.1,
            })
            .collect()
    }

    fn calibration_samples() -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let raw = (0..24)
            .map(|i| {
                let a = i as f64 * 0.3;
                [3.0 * a.sin() + 0.4, 3.0 * a.cos() - 0.2, -9.81 * 0.35 + 0.1 * a.sin()]
            })
            .collect();
        let compensated = (0..24).map(|i| [0.001 * (i % 3) as f64, -0.001, 0.0005]).collect();
        (raw, compensated)
    }

    /// Width and height from the IHDR chunk, after checking the PNG signature.
    fn png_size(path: &Path) -> (u32, u32) {
        let bytes = std::fs::read(path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{} is not a PNG", path.display());
        let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
        (be(&bytes[16..20]), be(&bytes[20..24]))
    }

    /// The figure pair exists with the expected size and title, and nothing else is in
    /// the folder (no temporary files).
    fn check_pair(dir: &Path, stem: &str, size: (u32, u32), title: &str) {
        let (png, svg) = figure_paths(&dir.join(stem));
        assert_eq!(png_size(&png), size);
        let svg_text = std::fs::read_to_string(&svg).unwrap();
        assert!(svg_text.starts_with("<svg") && svg_text.trim_end().ends_with("</svg>"));
        assert!(svg_text.contains(title), "title missing from {}", svg.display());
        assert!(svg_text.contains("font-family=\"sans-serif\""));
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, vec![format!("{stem}.png"), format!("{stem}.svg")]);
    }

    #[test]
    fn fonts_register_once_and_idempotently() {
        register_fonts().unwrap();
        register_fonts().unwrap();
        // The registered family resolves, so text can be measured.
        let font = (FONT_FAMILY, 20).into_font();
        let (w, h) = font.box_size("Episode").unwrap();
        assert!(w > 30 && h > 5, "{w} × {h}");
    }

    #[test]
    fn episode_figure_writes_png_and_svg() {
        let dir = tempfile::tempdir().unwrap();
        let records = episodes(40, 0.0);
        episode_figure(&records, "Fig. 9 SARSA online training", &dir.path().join("fig9.sarsa"))
            .unwrap();
        check_pair(dir.path(), "fig9.sarsa", (1200, 1000), "Fig. 9 SARSA online training");
        let svg = std::fs::read_to_string(dir.path().join("fig9.sarsa.svg")).unwrap();
        for caption in [
            "(a) Cumulative reward in each episode",
            "(b) Adjustment steps in each episode",
            "(c) Insertion depth in each episode",
            "Insertion depth (mm)",
            "success depth 30 mm",
            "failed episode",
        ] {
            assert!(svg.contains(caption), "missing {caption}");
        }
    }

    #[test]
    fn failed_episodes_are_marked_red() {
        let dir = tempfile::tempdir().unwrap();
        let mut records = episodes(10, 0.0);
        records.iter_mut().for_each(|r| r.success = true);
        episode_figure(&records, "all good", &dir.path().join("ok")).unwrap();
        records[4].success = false;
        episode_figure(&records, "one failure", &dir.path().join("bad")).unwrap();
        // plotters writes RED as #FF0000 in the SVG; the legend swatch is always there, so
        // compare counts: the failed episode adds a cross.
        let red = |name: &str| {
            std::fs::read_to_string(dir.path().join(name)).unwrap().matches("#FF0000").count()
        };
        assert!(red("bad.svg") > red("ok.svg"), "{} vs {}", red("bad.svg"), red("ok.svg"));
    }

    #[test]
    fn aggregate_figure_draws_a_band() {
        let dir = tempfile::tempdir().unwrap();
        let runs: Vec<_> = (0..4).map(|s| episodes(30 + s, s as f64 * 0.5)).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        aggregate_figure(&runs, "DDPG, 4 seeds", &dir.path().join("fig12_mean"), &mut rng).unwrap();
        check_pair(dir.path(), "fig12_mean", (1200, 1000), "DDPG, 4 seeds");
        let svg = std::fs::read_to_string(dir.path().join("fig12_mean.svg")).unwrap();
        assert!(svg.contains("mean of 4 seeds") && svg.contains("95 % bootstrap interval"));
        assert!(svg.contains("<polygon"), "no shaded band");
        // Reproducible from the stream it is given.
        let again = tempfile::tempdir().unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        aggregate_figure(&runs, "DDPG, 4 seeds", &again.path().join("fig12_mean"), &mut rng)
            .unwrap();
        let svg_again = std::fs::read_to_string(again.path().join("fig12_mean.svg")).unwrap();
        assert_eq!(svg, svg_again);
    }

    #[test]
    fn trajectory_figure_writes_png_and_svg() {
        let dir = tempfile::tempdir().unwrap();
        let mut steps = steps_of_one_episode();
        // A record of another episode is ignored, not joined to the line.
        let mut stray = steps[0].clone();
        stray.episode = 5;
        stray.fx = 1.0e6;
        steps.push(stray);
        trajectory_figure(&steps, "Episode 4 forces", &dir.path().join("traj")).unwrap();
        check_pair(dir.path(), "traj", TWO_PANEL_FIGURE_SIZE, "Episode 4 forces");
        let svg = std::fs::read_to_string(dir.path().join("traj.svg")).unwrap();
        for label in ["Fx", "Fy", "Fz", "|F|", "Contact force (N)", "Adjustment step"] {
            assert!(svg.contains(label), "missing {label}");
        }
        // The stray 1e6 N would stretch the force axis to hundreds of thousands.
        assert!(!svg.contains("1000000") && !svg.contains(">200000<"));
    }

    #[test]
    fn calibration_figure_writes_png_and_svg() {
        let dir = tempfile::tempdir().unwrap();
        let (raw, compensated) = calibration_samples();
        calibration_figure(&raw, &compensated, "Gravity compensation", &dir.path().join("fig11"))
            .unwrap();
        check_pair(dir.path(), "fig11", TWO_PANEL_FIGURE_SIZE, "Gravity compensation");
        let svg = std::fs::read_to_string(dir.path().join("fig11.svg")).unwrap();
        assert!(svg.contains("(a) Uncompensated force data"));
        assert!(svg.contains("(b) Compensated force data"));
    }

    #[test]
    fn empty_and_non_finite_data_still_draw() {
        let dir = tempfile::tempdir().unwrap();
        episode_figure(&[], "empty", &dir.path().join("e1")).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        aggregate_figure(&[], "empty", &dir.path().join("e2"), &mut rng).unwrap();
        trajectory_figure(&[], "empty", &dir.path().join("e3")).unwrap();
        calibration_figure(&[], &[], "empty", &dir.path().join("e4")).unwrap();
        let mut records = episodes(5, 0.0);
        records[2].reward = f64::NAN;
        records[3].depth_mm = f64::INFINITY;
        episode_figure(&records, "nan", &dir.path().join("e5")).unwrap();
        assert_eq!(png_size(&dir.path().join("e5.png")), EPISODE_FIGURE_SIZE);
    }

    #[test]
    fn unwritable_path_is_an_error_and_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let records = episodes(5, 0.0);
        let missing = dir.path().join("no_such_folder").join("fig");
        let err = episode_figure(&records, "x", &missing).unwrap_err();
        assert!(err.to_string().contains("no_such_folder"), "{err}");
        let (raw, compensated) = calibration_samples();
        assert!(calibration_figure(&raw, &compensated, "x", &missing).is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);

        // The SVG target is a folder: the SVG cannot be renamed into place, and the PNG,
        // already drawn, must not appear alone either.
        std::fs::create_dir(dir.path().join("fig.svg")).unwrap();
        assert!(episode_figure(&records, "x", &dir.path().join("fig")).is_err());
        let names: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, vec!["fig.svg".to_string()]);
        assert_eq!(std::fs::read_dir(dir.path().join("fig.svg")).unwrap().count(), 0);
    }

    #[test]
    fn paths_append_the_extension() {
        let (png, svg) = figure_paths(Path::new("out/fig9.sarsa"));
        assert_eq!(png, Path::new("out/fig9.sarsa.png"));
        assert_eq!(svg, Path::new("out/fig9.sarsa.svg"));
    }

    #[test]
    fn tick_labels_and_ranges() {
        assert_eq!(tick(10.0, 40.0), "10");
        assert_eq!(tick(-0.0, 40.0), "0");
        assert_eq!(tick(-1e-12, 0.004), "0");
        assert_eq!(tick(2.5, 9.0), "2.5");
        assert_eq!(tick(2.0, 9.0), "2");
        // Steps of 0.0005 on an axis 0.004 wide stay distinct.
        assert_eq!(tick(0.0015, 0.004), "0.0015");
        assert_eq!(tick(0.002, 0.004), "0.002");
        assert_eq!(padded(&[], 0.1), (0.0, 1.0));
        assert_eq!(padded(&[3.0, 3.0], 0.1), (2.0, 4.0));
        assert_eq!(padded(&[0.0, 10.0], 0.1), (-1.0, 11.0));
    }
}
