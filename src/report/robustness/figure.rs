//! The robustness figure: success rate and mean reward per level, one panel per factor,
//! one line per method.

use crate::draw::{FONT_FAMILY, figure_paths, register_fonts};
use crate::error::{Error, Result};
use crate::experiment::robustness::{CONDITIONS, Condition, Factor, Method};
use crate::io::{write_atomic, write_atomic_with};
use crate::report::robustness::claims::method_label;
use crate::report::robustness::{RobustnessRow, find};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// Pixel size of the figure: five factor columns, success above reward.
const FIGURE_SIZE: (u32, u32) = (2000, 900);

/// One colour per method, in [`Method::ALL`] order.
const COLOURS: [RGBColor; 4] =
    [RGBColor(21, 101, 192), RGBColor(216, 67, 21), RGBColor(46, 125, 50), RGBColor(97, 97, 97)];

type DrawResult<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn font(size: u32) -> TextStyle<'static> {
    (FONT_FAMILY, size).into_font().color(&BLACK)
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rows: &[RobustnessRow],
    constant: Option<[f64; 3]>,
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let body = root.margin(10, 0, 0, 0).titled(
        "Robustness: success and reward per level, one factor shifted at a time",
        font(28),
    )?;
    let (legend_area, charts) = body.split_vertically(40);
    draw_legend(&legend_area, rows, constant)?;
    let panels = charts.split_evenly((2, Factor::SHIFTED.len()));
    for (p, area) in panels.iter().enumerate() {
        let factor = Factor::SHIFTED[p % Factor::SHIFTED.len()];
        draw_panel(area, rows, factor, p < Factor::SHIFTED.len())?;
    }
    Ok(())
}

/// One entry per method of `rows`, in a row above the panels.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    rows: &[RobustnessRow],
    constant: Option<[f64; 3]>,
) -> DrawResult<DB> {
    let mut x = 20;
    for (m, method) in Method::ALL.into_iter().enumerate() {
        if !rows.iter().any(|r| r.method == method.name()) {
            continue;
        }
        let label = method_label(method.name(), constant);
        area.draw(&PathElement::new([(x, 20), (x + 30, 20)], COLOURS[m].stroke_width(3)))?;
        area.draw(&Circle::new((x + 15, 20), 4, COLOURS[m].filled()))?;
        area.draw_text(&label, &font(18).pos(Pos::new(HPos::Left, VPos::Center)), (x + 38, 20))?;
        x += 60 + 11 * label.chars().count() as i32;
    }
    Ok(())
}

/// The value a panel draws of `r` (the success rate in %, or the mean reward) and its
/// interval.
fn value(r: &RobustnessRow, success: bool) -> (f64, f64, f64) {
    if success {
        (100.0 * r.success_rate, 100.0 * r.success_ci_lo, 100.0 * r.success_ci_hi)
    } else {
        (r.mean_reward, r.reward_ci_lo, r.reward_ci_hi)
    }
}

/// The y range of a panel: 0–105 % for success, the rows' values and intervals padded by
/// 8 % for the reward.
fn y_range(rows: &[RobustnessRow], factor: Factor, success: bool) -> (f64, f64) {
    if success {
        return (0.0, 105.0);
    }
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for r in rows.iter().filter(|r| r.factor == factor.name()) {
        let (v, a, b) = value(r, false);
        for v in [v, a, b] {
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    if lo.is_finite() && hi > lo {
        let pad = 0.08 * (hi - lo);
        (lo - pad, hi + pad)
    } else if lo.is_finite() {
        (lo - 1.0, hi + 1.0)
    } else {
        (0.0, 1.0)
    }
}

/// The panel of `factor`: success (`success`) or reward per level, one line per method.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    rows: &[RobustnessRow],
    factor: Factor,
    success: bool,
) -> DrawResult<DB> {
    let levels: Vec<&Condition> = CONDITIONS.iter().filter(|c| c.factor == factor).collect();
    let (lo, hi) = y_range(rows, factor, success);
    let n = levels.len() as f64;
    let caption = if success { factor.describe().to_string() } else { String::new() };
    let tick = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 {
            levels.get(i as usize).map(|c| c.level.to_string()).unwrap_or_default()
        } else {
            String::new()
        }
    };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, font(20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.4..(n - 0.6), lo..hi)?;
    chart
        .configure_mesh()
        .x_labels(levels.len())
        .x_label_formatter(&tick)
        .y_desc(if success { "success rate, %" } else { "mean reward" })
        .x_desc(factor.describe())
        .label_style(font(14))
        .axis_desc_style(font(15))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.08))
        .draw()?;
    for (m, method) in Method::ALL.into_iter().enumerate() {
        let points: Vec<(f64, f64, f64, f64)> = levels
            .iter()
            .enumerate()
            .filter_map(|(i, c)| {
                let (v, a, b) = value(find(rows, method.name(), &c.key())?, success);
                // Methods side by side at a level, so equal values stay visible.
                let x = i as f64 + 0.06 * (m as f64 - 1.5);
                Some((x, v, a, b))
            })
            .collect();
        let colour = COLOURS[m];
        chart.draw_series(LineSeries::new(
            points.iter().map(|p| (p.0, p.1)),
            colour.stroke_width(2),
        ))?;
        chart.draw_series(points.iter().map(|p| Circle::new((p.0, p.1), 4, colour.filled())))?;
        chart.draw_series(points.iter().filter(|p| p.2.is_finite() && p.3.is_finite()).map(
            |p| PathElement::new([(p.0, p.2), (p.0, p.3)], colour.mix(0.6).stroke_width(1)),
        ))?;
    }
    Ok(())
}

/// Draw the figure to `<stem>.svg` and `<stem>.png`, each atomically, the PNG renamed into
/// place only after the SVG (as every figure of [`crate::draw`]).
pub fn write_figure(rows: &[RobustnessRow], constant: Option<[f64; 3]>, stem: &Path) -> Result<()> {
    register_fonts()?;
    let (png, svg) = figure_paths(stem);
    let failed = |path: &Path, e: &dyn std::fmt::Display| {
        Error::format(path, format!("drawing the figure: {e}"))
    };
    let mut svg_text = String::new();
    {
        let root = SVGBackend::with_string(&mut svg_text, FIGURE_SIZE).into_drawing_area();
        draw(&root, rows, constant).and_then(|()| root.present()).map_err(|e| failed(&svg, &e))?;
    }
    write_atomic_with(&png, |tmp| {
        let name = tmp.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let drawn_to = tmp.with_file_name(format!("{name}.png"));
        let outcome = {
            let root = BitMapBackend::new(&drawn_to, FIGURE_SIZE).into_drawing_area();
            draw(&root, rows, constant).and_then(|()| root.present()).map_err(|e| failed(&png, &e))
        };
        let outcome =
            outcome.and_then(|()| std::fs::rename(&drawn_to, tmp).map_err(|e| Error::io(&png, e)));
        if outcome.is_err() {
            let _ = std::fs::remove_file(&drawn_to);
        }
        outcome?;
        write_atomic(&svg, svg_text.as_bytes())
    })
}
