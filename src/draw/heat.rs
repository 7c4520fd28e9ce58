//! Heat maps: a grid of coloured cells per panel with a colour scale (the sweep's).

use crate::draw::chart::{CAPTION_HEIGHT, DrawResult, Drawing, text};
use crate::error::Result;
use plotters::chart::ChartBuilder;
use plotters::coord::Shift;
use plotters::drawing::DrawingArea;
use plotters::element::Rectangle;
use plotters::prelude::DrawingBackend;
use plotters::style::full_palette::GREY_500;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{BLACK, Color, RED, RGBColor, WHITE};
use std::path::Path;

/// One cell of a heat map: its value and the text written in it.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatCell {
    /// The value that sets the colour (NaN: no data, drawn grey).
    pub value: f64,
    /// Text drawn in the cell.
    pub label: String,
    /// How the cell is outlined: what [`HeatMap::outline_legend`] says the outlines mean.
    pub outline: Outline,
}

/// A heat-map cell's outline: a few cells singled out, so that the outline says something.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outline {
    /// A thin white line, as every cell.
    None,
    /// A thick black line.
    Primary,
    /// A thick red line.
    Secondary,
    /// Both: a thick black line inside a thick red one.
    Both,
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
    /// What the outlines mean, after the colour scale (empty when no cell is outlined).
    pub outline_legend: String,
}

/// Width of one heat-map panel, px.
const HEAT_PANEL_WIDTH: u32 = 420;
/// Text size of a cell's first line (its value), px; the other lines are 3 px smaller.
const CELL_TEXT: u32 = 19;
/// Line pitch of a cell's text, px.
const CELL_LINE: i32 = 21;

/// Relative luminance (0 black … 1 white) of a colour, to choose legible text on it.
fn luminance(c: RGBColor) -> f64 {
    (0.2126 * f64::from(c.0) + 0.7152 * f64::from(c.1) + 0.0722 * f64::from(c.2)) / 255.0
}

impl Drawing for HeatMap {
    fn size(&self) -> (u32, u32) {
        (HEAT_PANEL_WIDTH * self.panels.len().max(1) as u32 + 40, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let body = root.margin(10, 0, 0, 0).titled(&self.title, text(24))?;
        let (body, scale_strip) = body.split_vertically(body.dim_in_pixel().1.saturating_sub(64));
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
        for (panel, area) in self.panels.iter().zip(&areas) {
            self.draw_panel(panel, area, &colour)?;
        }
        self.draw_scale(&scale_strip, lo, hi)
    }
}

impl HeatMap {
    /// One panel: its caption, axes, and a cell per value coloured by `colour`.
    fn draw_panel<DB: DrawingBackend>(
        &self,
        panel: &HeatPanel,
        area: &DrawingArea<DB, Shift>,
        colour: &dyn Fn(f64) -> RGBColor,
    ) -> DrawResult<DB> {
        let columns = self.x_ticks.len();
        let rows = self.y_ticks.len();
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
                let inset = |d: f64| [(x0 + d, y0 + d), (x0 + 1.0 - d, y0 + 1.0 - d)];
                let thin = Rectangle::new(inset(0.03), WHITE.stroke_width(1));
                chart.draw_series(std::iter::once(thin))?;
                let outer = matches!(cell.outline, Outline::Secondary | Outline::Both);
                let inner = matches!(cell.outline, Outline::Primary | Outline::Both);
                if outer {
                    chart.draw_series(std::iter::once(Rectangle::new(
                        inset(0.04),
                        RED.stroke_width(5),
                    )))?;
                }
                if inner {
                    let d = if outer { 0.11 } else { 0.04 };
                    chart.draw_series(std::iter::once(Rectangle::new(
                        inset(d),
                        BLACK.stroke_width(5),
                    )))?;
                }
                // Black text on the light end of the ramp, white on the dark end.
                let ink = if luminance(fill) > 0.45 { BLACK } else { WHITE };
                let centre = chart.backend_coord(&(x0 + 0.5, y0 + 0.5));
                let lines: Vec<&str> = cell.label.lines().collect();
                for (i, line) in lines.iter().enumerate() {
                    // The first line (the value) larger than the rest.
                    let size = if i == 0 { CELL_TEXT } else { CELL_TEXT - 3 };
                    let offset = (2 * i as i32 + 1 - lines.len() as i32) * CELL_LINE / 2;
                    upper.draw_text(
                        line,
                        &text(size).color(&ink).pos(Pos::new(HPos::Center, VPos::Center)),
                        (
                            centre.0 - upper.get_base_pixel().0,
                            centre.1 - upper.get_base_pixel().1 + offset,
                        ),
                    )?;
                }
            }
        }
        Ok(())
    }

    /// The colour scale, worst (left) to best (right), from `lo` to `hi`.
    fn draw_scale<DB: DrawingBackend>(
        &self,
        strip: &DrawingArea<DB, Shift>,
        lo: f64,
        hi: f64,
    ) -> DrawResult<DB> {
        let (w, _) = strip.dim_in_pixel();
        let n = 40;
        let x0 = w as i32 / 4;
        let span = w as i32 / 2;
        for i in 0..n {
            let a = x0 + span * i / n;
            let b = x0 + span * (i + 1) / n;
            strip.draw(&Rectangle::new(
                [(a, 8), (b, 24)],
                heat_colour(i as f64 / (n - 1) as f64).filled(),
            ))?;
        }
        let style = text(14).pos(Pos::new(HPos::Right, VPos::Center));
        strip.draw_text(&format!("{lo:.2}"), &style, (x0 - 6, 16))?;
        let style = text(14).pos(Pos::new(HPos::Left, VPos::Center));
        strip.draw_text(&format!("{hi:.2}   {}", self.scale_label), &style, (x0 + span + 6, 16))?;
        if !self.outline_legend.is_empty() {
            let style = text(16).pos(Pos::new(HPos::Center, VPos::Center));
            strip.draw_text(&self.outline_legend, &style, (w as i32 / 2, 40))?;
        }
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
