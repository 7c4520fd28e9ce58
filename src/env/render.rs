//! A side view of the peg in the hole: what the Python env's `render()` returns and what an
//! animation of an episode is made of.
//!
//! The view is the vertical plane through the hole axis that contains the peg axis (the
//! tilt plane). The hole is drawn as its section by that plane (the two walls and the
//! floor); the peg is drawn as its projection onto it, which for a cylinder whose axis lies
//! in a plane parallel to the view is exactly a rectangle of the peg's diameter. The tilt
//! therefore always leans to the right, and an offset of the tip out of that plane is not
//! shown (the section would make a peg off the plane look thinner than it is). Drawn over
//! it: the contact points (projected), the contact force on the peg (projected, from their
//! centroid), a depth scale with the success depth, and a panel with the stiffness, depth,
//! force and tilt in figures.
//!
//! Everything is drawn by plotters into memory ([`SideView::render_rgb`]), so no display is
//! needed; [`SideView::write_png`] and [`SideView::write_gif`] write one frame or an
//! animation atomically. A [`Frame`] holds plain values, captured from an environment with
//! [`Frame::capture`] or built by hand (e.g. from a saved run's rows).
//!
//! Text uses the DejaVu Sans font embedded in the binary, registered once for every figure
//! of the crate by [`crate::draw::register_fonts`].

use crate::draw::{FONT_FAMILY, register_fonts};
use crate::env::peg::{PegAction, PegInHole, PegInfo};
use crate::error::{Error, Result};
use crate::io::write_atomic_with;
use crate::sim::contact::{ContactModel, ContactPoint};
use crate::sim::geometry::{GeometryConfig, PegPose};
use plotters::chart::ChartContext;
use plotters::coord::Shift;
use plotters::coord::cartesian::Cartesian2d;
use plotters::coord::types::RangedCoordf64;
use plotters::drawing::{DrawingArea, DrawingAreaErrorKind, IntoDrawingArea};
use plotters::element::{Circle, PathElement, Polygon, Rectangle, Text};
use plotters::prelude::{BitMapBackend, ChartBuilder, DrawingBackend};
use plotters::series::DashedLineSeries;
use plotters::style::full_palette::{BLUE_700, GREEN_700, GREY_400, GREY_600};
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{BLACK, Color, IntoFont, RED, RGBColor, TextStyle, WHITE};
use std::path::Path;

/// The smallest and largest image side, px: below 160 the text panel does not fit; above
/// 4096 a frame is 48 MB, more than any video or notebook wants.
pub const SIZE_RANGE: (u32, u32) = (160, 4096);

/// The default frame size, px (width, height): even sides, as video encoders want.
pub const DEFAULT_SIZE: (u32, u32) = (480, 480);

/// Length of the force arrow per newton, mm of the scene.
const ARROW_MM_PER_N: f64 = 2.0;

/// Longest force arrow, mm of the scene (10 N): longer would leave the view; the panel gives
/// the magnitude in figures.
const ARROW_MAX_MM: f64 = 20.0;

/// Below this force no arrow is drawn, N (a free peg reads zero).
const ARROW_MIN_N: f64 = 0.05;

/// What drawing on a backend returns.
type DrawResult<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// One moment of an episode, in plain values.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The peg's pose.
    pub pose: PegPose,
    /// The active contact points, hole frame.
    pub contacts: Vec<ContactPoint>,
    /// The contact force on the peg, hole frame, N.
    pub force_n: [f64; 3],
    /// The stiffness [K1, K2, K3] (N/mm, N/mm, N·m/rad) the last step applied; `None`
    /// before the first step, or for a position-control step (see `action`).
    pub stiffness: Option<[f64; 3]>,
    /// Insertion depth h, mm.
    pub depth_mm: f64,
    /// A line of text under the figures, e.g. `step 12 · success`.
    pub caption: String,
}

impl Frame {
    /// The current state of `env`: its pose, the contact points at it (from a fresh
    /// [`ContactModel`] of the env's contact config, so the env's own contact history is
    /// untouched), and the true contact force, the action and the outcome of the last step
    /// `last` (`None` right after `reset`: no force, no stiffness).
    pub fn capture(env: &PegInHole, last: Option<(&PegInfo, &PegAction)>) -> Frame {
        let pose = env.pose();
        let contacts = ContactModel::new(env.config().contact.clone()).points(env.scene(), &pose);
        let (force_n, stiffness, caption) = match last {
            None => ([0.0; 3], None, "start".to_string()),
            Some((info, action)) => {
                let f = info.contact.force;
                let stiffness = match *action {
                    PegAction::Stiffness { k_xy, k_z, k_rot } => Some([k_xy, k_z, k_rot]),
                    PegAction::PositionX { .. } => None,
                };
                let mut caption = format!("step {}", info.step);
                if let PegAction::PositionX { dx_mm } = *action {
                    caption.push_str(&format!(" · x {dx_mm:+} mm"));
                }
                if let Some(o) = info.outcome {
                    caption.push_str(&format!(" · {}", o.as_str()));
                }
                ([f.x, f.y, f.z], stiffness, caption)
            }
        };
        Frame { pose, contacts, force_n, stiffness, depth_mm: pose.depth_mm(), caption }
    }

    /// The magnitude of the contact force, N.
    pub fn force_norm(&self) -> f64 {
        self.force_n.iter().map(|f| f * f).sum::<f64>().sqrt()
    }
}

/// How frames are drawn: the scene's dimensions, the success depth marked on the depth
/// scale, and the image size.
#[derive(Debug, Clone, PartialEq)]
pub struct SideView {
    geometry: GeometryConfig,
    success_depth_mm: f64,
    size: (u32, u32),
}

impl SideView {
    /// A view of `geometry` with `success_depth_mm` marked, `size` = (width, height) px.
    ///
    /// # Errors
    /// If a side of `size` is outside [`SIZE_RANGE`] (naming `render size` and the range).
    pub fn new(geometry: GeometryConfig, success_depth_mm: f64, size: (u32, u32)) -> Result<Self> {
        let (lo, hi) = SIZE_RANGE;
        for (side, v) in [("width", size.0), ("height", size.1)] {
            if !(lo..=hi).contains(&v) {
                return Err(Error::argument(
                    "render size",
                    format!("the {side} must be in [{lo}, {hi}] px, got {v}"),
                ));
            }
        }
        Ok(SideView { geometry, success_depth_mm, size })
    }

    /// The view of `env`'s geometry and success depth, at `size`.
    ///
    /// # Errors
    /// As [`SideView::new`].
    pub fn of(env: &PegInHole, size: (u32, u32)) -> Result<Self> {
        let c = env.config();
        SideView::new(c.geometry.clone(), c.task.success_depth_mm, size)
    }

    /// The image size, px (width, height).
    pub fn size(&self) -> (u32, u32) {
        self.size
    }

    /// `frame` as an RGB image, row by row from the top, 3 bytes a pixel: width × height × 3
    /// bytes (the `(H, W, 3)` uint8 array of Gymnasium's `rgb_array`).
    ///
    /// # Errors
    /// If the embedded font cannot be registered or plotters fails to draw.
    pub fn render_rgb(&self, frame: &Frame) -> Result<Vec<u8>> {
        register_fonts()?;
        let (w, h) = self.size;
        let mut buffer = vec![0u8; w as usize * h as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut buffer, self.size).into_drawing_area();
            self.draw(&root, frame)
                .and_then(|()| root.present())
                .map_err(|e| draw_error("the frame", e))?;
        }
        Ok(buffer)
    }

    /// Write `frame` as a PNG at `path`, atomically.
    ///
    /// # Errors
    /// As [`SideView::render_rgb`], or if the file cannot be written.
    pub fn write_png(&self, frame: &Frame, path: &Path) -> Result<()> {
        // Encoded in memory and written with one checked write (crate::io::png_bytes).
        let rgb = self.render_rgb(frame)?;
        let bytes = crate::io::png_bytes(&rgb, self.size).map_err(|e| Error::io(path, e))?;
        crate::io::write_atomic(path, &bytes)
    }

    /// Write `frames` as an animated GIF at `path` (looping, `delay_ms` per frame, rounded
    /// to GIF's 10 ms), atomically.
    ///
    /// # Errors
    /// If `frames` is empty, `delay_ms` is not in [10, 60 000], or drawing or writing fails.
    pub fn write_gif(&self, frames: &[Frame], delay_ms: u32, path: &Path) -> Result<()> {
        if frames.is_empty() {
            return Err(Error::argument(
                "frames",
                format!("{}: no frames to animate", path.display()),
            ));
        }
        if !(10..=60_000).contains(&delay_ms) {
            return Err(Error::argument(
                "animation delay",
                format!("must be in [10, 60000] ms, got {delay_ms}"),
            ));
        }
        register_fonts()?;
        let name = path.display().to_string();
        write_atomic_with(path, |tmp| {
            let backend = BitMapBackend::gif(tmp, self.size, delay_ms)
                .map_err(|e| Error::Other(format!("{name}: cannot start the GIF: {e}")))?;
            let root = backend.into_drawing_area();
            for frame in frames {
                // Each `present` encodes the frame drawn since the last one.
                self.draw(&root, frame)
                    .and_then(|()| root.present())
                    .map_err(|e| draw_error(&name, e))?;
            }
            Ok(())
        })
    }

    /// Draw `frame` on `root`: the scene on the left, the figures on the right.
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        frame: &Frame,
    ) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let (w, h) = self.size;
        // The scene is tall and narrow (83 × 33 mm with the defaults): 45 % of the width.
        let (scene, panel) = root.split_horizontally(w * 45 / 100);
        let font = (h / 30).max(10);
        self.draw_scene(&scene, frame, font)?;
        self.draw_panel(&panel, frame, font)
    }

    /// The scene: the hole's block, its depth scale, the peg and the contact, drawn in that
    /// order so that the peg covers the block and the contact covers the peg.
    fn draw_scene<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        frame: &Frame,
        font: u32,
    ) -> DrawResult<DB> {
        let (mut chart, scale) = self.scene_chart(area, font)?;
        self.draw_block(&mut chart, &scale)?;
        self.draw_depth_scale(&mut chart, &scale)?;
        let plane = TiltPlane::of(&frame.pose);
        self.draw_peg(&mut chart, &scale, frame, &plane)?;
        draw_contact(&mut chart, &scale, frame, &plane)
    }

    /// The chart of the scene in mm, with equal scales on both axes: from a strip of the
    /// floor below the hole to a little above the peg's length.
    fn scene_chart<'a, DB: DrawingBackend>(
        &self,
        area: &'a DrawingArea<DB, Shift>,
        font: u32,
    ) -> std::result::Result<(SceneChart<'a, DB>, SceneScale), DrawingAreaErrorKind<DB::ErrorType>>
    {
        let g = &self.geometry;
        let r = g.hole_diameter_mm / 2.0;
        let depth = g.hole_depth_mm;
        // A strip of the floor below the hole; the block's width shown on each side of the
        // hole at most 8 mm (a thicker wall adds only grey).
        let floor = 4.0_f64;
        let wall = g.wall_thickness_mm.min(8.0);
        let z_lo = -depth - floor;
        let z_hi = g.peg_length_mm + 4.0;
        let margin = 6u32;
        let (aw, ah) = area.dim_in_pixel();
        let plot_w = aw.saturating_sub(2 * margin).max(1) as f64;
        let plot_h = ah.saturating_sub(2 * margin).max(1) as f64;
        // The half-width follows from the height's mm per px, and is at least the block's
        // plus room for the depth labels left of it.
        let mm_per_px = (z_hi - z_lo) / plot_h;
        let labels_mm = 2.2 * font as f64 * mm_per_px;
        let half = (plot_w * mm_per_px / 2.0).max(r + wall + labels_mm);
        let chart =
            ChartBuilder::on(area).margin(margin).build_cartesian_2d(-half..half, z_lo..z_hi)?;
        Ok((chart, SceneScale { r, wall, depth, z_lo, mm_per_px, font }))
    }

    /// The hole's block: the walls' section and the floor, with the success depth dashed
    /// across the hole.
    fn draw_block<DB: DrawingBackend>(
        &self,
        chart: &mut SceneChart<'_, DB>,
        scale: &SceneScale,
    ) -> DrawResult<DB> {
        let SceneScale { r, wall, depth, z_lo, .. } = *scale;
        let block = GREY_400.filled();
        chart.draw_series([
            Rectangle::new([(-r - wall, -depth), (-r, 0.0)], block),
            Rectangle::new([(r, -depth), (r + wall, 0.0)], block),
            Rectangle::new([(-r - wall, z_lo), (r + wall, -depth)], block),
        ])?;
        let s = -self.success_depth_mm;
        chart.draw_series(DashedLineSeries::new(
            [(-r, s), (r, s)],
            4,
            3,
            GREEN_700.stroke_width(1),
        ))?;
        Ok(())
    }

    /// The depth scale left of the block: a tick every 5 mm, labelled every 10 mm.
    fn draw_depth_scale<DB: DrawingBackend>(
        &self,
        chart: &mut SceneChart<'_, DB>,
        scale: &SceneScale,
    ) -> DrawResult<DB> {
        let (x_scale, tick) = scale.ruler();
        let font = scale.font;
        let label_style = text(font * 4 / 5).pos(Pos::new(HPos::Right, VPos::Center));
        for d in (0..=(scale.depth as i32)).step_by(5) {
            let z = -(d as f64);
            let len = if d % 10 == 0 { tick } else { tick / 2.0 };
            chart.draw_series([PathElement::new([(x_scale - len, z), (x_scale, z)], BLACK)])?;
            if d % 10 == 0 {
                chart.draw_series([Text::new(
                    d.to_string(),
                    (x_scale - tick * 1.3, z),
                    label_style.clone(),
                )])?;
            }
        }
        chart.draw_series([Text::new(
            "h, mm".to_string(),
            (x_scale, tick * 1.2),
            text(font * 4 / 5).pos(Pos::new(HPos::Center, VPos::Bottom)),
        )])?;
        Ok(())
    }

    /// The peg, as its projection on the tilt plane, and its depth marked on the scale.
    fn draw_peg<DB: DrawingBackend>(
        &self,
        chart: &mut SceneChart<'_, DB>,
        scale: &SceneScale,
        frame: &Frame,
        plane: &TiltPlane,
    ) -> DrawResult<DB> {
        let g = &self.geometry;
        let (tip, axis) = (plane.tip(&frame.pose), plane.axis);
        let normal = (axis.1, -axis.0);
        let rp = g.peg_diameter_mm / 2.0;
        let l = g.peg_length_mm;
        let corner = |along: f64, side: f64| {
            (tip.0 + along * axis.0 + side * normal.0, tip.1 + along * axis.1 + side * normal.1)
        };
        let outline = vec![corner(0.0, -rp), corner(0.0, rp), corner(l, rp), corner(l, -rp)];
        chart.draw_series([Polygon::new(outline.clone(), BLUE_700.mix(0.35).filled())])?;
        let mut closed = outline;
        closed.push(closed[0]);
        chart.draw_series([PathElement::new(closed, BLUE_700.stroke_width(2))])?;
        // A blue mark across the block's wall.
        let (x_scale, tick) = scale.ruler();
        let h = -frame.depth_mm;
        chart.draw_series([PathElement::new(
            [(x_scale - tick, h), (-scale.r, h)],
            BLUE_700.stroke_width(2),
        )])?;
        Ok(())
    }

    fn draw_panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        frame: &Frame,
        font: u32,
    ) -> DrawResult<DB> {
        let force = frame.force_norm();
        let tilt = frame.pose.tilt_angle().to_degrees();
        let mut lines = vec![
            ("side view, tilt plane".to_string(), GREY_600),
            (format!("depth h = {:.2} mm", frame.depth_mm), BLACK),
            (format!("contact |F| = {force:.2} N"), BLACK),
            (format!("tilt = {tilt:.2}°"), BLACK),
            (format!("contact points: {}", frame.contacts.len()), BLACK),
            (String::new(), BLACK),
        ];
        match frame.stiffness {
            Some([k1, k2, k3]) => {
                lines.push((format!("K1 (x, y) = {k1:.3} N/mm"), BLUE_700));
                lines.push((format!("K2 (z) = {k2:.3} N/mm"), BLUE_700));
                lines.push((format!("K3 (rot) = {k3:.3} N·m/rad"), BLUE_700));
            }
            None => lines.push(("stiffness: none yet".to_string(), GREY_600)),
        }
        lines.push((String::new(), BLACK));
        lines.push((frame.caption.clone(), BLACK));
        let step = (font as f64 * 1.45) as i32;
        let x = font as i32 / 2;
        let mut y = font as i32;
        for (line, colour) in &lines {
            area.draw_text(line, &text(font).color(colour), (x, y))?;
            y += step;
        }
        // The legend, at the bottom.
        let (_, ah) = area.dim_in_pixel();
        let small = font * 4 / 5;
        let y0 = ah as i32 - 3 * step;
        let dot = (font / 3).max(3) as i32;
        area.draw(&Circle::new((x + dot, y0 + small as i32 / 2), dot as u32, RED.filled()))?;
        area.draw_text("contact point", &text(small), (x + 3 * dot, y0))?;
        let y1 = y0 + step;
        area.draw(&PathElement::new(
            [(x, y1 + small as i32 / 2), (x + 4 * dot, y1 + small as i32 / 2)],
            RED.stroke_width(3),
        ))?;
        area.draw_text(
            &format!("contact force, {ARROW_MM_PER_N} mm per N"),
            &text(small),
            (x + 5 * dot, y1),
        )?;
        let y2 = y1 + step;
        area.draw(&PathElement::new(
            [(x, y2 + small as i32 / 2), (x + 4 * dot, y2 + small as i32 / 2)],
            GREEN_700.stroke_width(2),
        ))?;
        area.draw_text(
            &format!("success depth {} mm", self.success_depth_mm),
            &text(small),
            (x + 5 * dot, y2),
        )
    }
}

/// The chart the scene is drawn on: mm of the tilt plane, horizontal and vertical.
type SceneChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// What the parts of the scene are drawn to: the hole's radius and depth, the wall shown
/// beside it, the bottom of the floor strip (mm), the mm a pixel spans on both axes, and
/// the font size the marks follow.
#[derive(Clone, Copy)]
struct SceneScale {
    r: f64,
    wall: f64,
    depth: f64,
    z_lo: f64,
    mm_per_px: f64,
    font: u32,
}

impl SceneScale {
    /// Where the depth scale stands (the block's left edge) and its long tick, mm.
    fn ruler(&self) -> (f64, f64) {
        (-self.r - self.wall, 0.8 * self.font as f64 * self.mm_per_px)
    }
}

/// The vertical plane the scene is drawn in: `u`, its horizontal unit direction, and the
/// peg axis in (u, z) coordinates.
struct TiltPlane {
    u: [f64; 2],
    axis: (f64, f64),
}

impl TiltPlane {
    /// The plane containing `pose`'s axis. An upright peg has no tilt plane: the tip's
    /// offset direction is used, or x.
    fn of(pose: &PegPose) -> Self {
        let a = pose.axis();
        let horizontal = (a.x * a.x + a.y * a.y).sqrt();
        let u = if horizontal > 1e-9 {
            [a.x / horizontal, a.y / horizontal]
        } else {
            let t = (pose.tip.x * pose.tip.x + pose.tip.y * pose.tip.y).sqrt();
            if t > 1e-9 { [pose.tip.x / t, pose.tip.y / t] } else { [1.0, 0.0] }
        };
        // The axis has no component normal to the plane, so its projection is a unit vector.
        TiltPlane { u, axis: (horizontal, a.z) }
    }

    /// `p` (hole frame, mm) projected on the plane.
    fn project(&self, p: [f64; 3]) -> (f64, f64) {
        (p[0] * self.u[0] + p[1] * self.u[1], p[2])
    }

    /// The peg's tip, projected.
    fn tip(&self, pose: &PegPose) -> (f64, f64) {
        self.project([pose.tip.x, pose.tip.y, pose.tip.z])
    }
}

/// The contact points and the contact force on the peg, an arrow from their centroid (from
/// the tip when there are none), its length [`ARROW_MM_PER_N`] up to [`ARROW_MAX_MM`].
fn draw_contact<DB: DrawingBackend>(
    chart: &mut SceneChart<'_, DB>,
    scale: &SceneScale,
    frame: &Frame,
    plane: &TiltPlane,
) -> DrawResult<DB> {
    let points: Vec<(f64, f64)> =
        frame.contacts.iter().map(|c| plane.project([c.point.x, c.point.y, c.point.z])).collect();
    let px = (scale.font / 3).max(3);
    chart.draw_series(points.iter().map(|&p| Circle::new(p, px, RED.filled())))?;
    let norm = frame.force_norm();
    if norm > ARROW_MIN_N {
        let from = if points.is_empty() {
            plane.tip(&frame.pose)
        } else {
            let n = points.len() as f64;
            (
                points.iter().map(|p| p.0).sum::<f64>() / n,
                points.iter().map(|p| p.1).sum::<f64>() / n,
            )
        };
        let (fs, fz) = plane.project(frame.force_n);
        let k = (norm * ARROW_MM_PER_N).min(ARROW_MAX_MM) / norm;
        let to = (from.0 + fs * k, from.1 + fz * k);
        chart.draw_series(arrow(
            from,
            to,
            scale.mm_per_px * px as f64 * 2.5,
            RED.stroke_width(3),
        ))?;
    }
    Ok(())
}

/// A line from `from` to `to` with a two-stroke head `head` long (chart units).
fn arrow(
    from: (f64, f64),
    to: (f64, f64),
    head: f64,
    style: plotters::style::ShapeStyle,
) -> Vec<PathElement<(f64, f64)>> {
    let (dx, dy) = (to.0 - from.0, to.1 - from.1);
    let len = (dx * dx + dy * dy).sqrt().max(1e-12);
    let (ux, uy) = (dx / len, dy / len);
    let head = head.min(len * 0.6);
    // Two strokes at ±28° from the shaft, back from the point.
    let (c, s) = (28f64.to_radians().cos(), 28f64.to_radians().sin());
    let side = |sign: f64| {
        (to.0 - head * (ux * c - sign * uy * s), to.1 - head * (uy * c + sign * ux * s))
    };
    vec![PathElement::new([from, to], style), PathElement::new([side(1.0), to, side(-1.0)], style)]
}

fn text(size: u32) -> TextStyle<'static> {
    (FONT_FAMILY, size).into_font().color(&RGBColor(0, 0, 0))
}

fn draw_error<E: std::error::Error + Send + Sync>(what: &str, e: DrawingAreaErrorKind<E>) -> Error {
    Error::Other(format!("{what}: cannot draw the side view: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::Environment;
    use crate::env::peg::PegEnvConfig;

    fn view() -> SideView {
        SideView::new(GeometryConfig::default(), 30.0, (240, 200)).unwrap()
    }

    fn pixel(rgb: &[u8], w: u32, x: u32, y: u32) -> [u8; 3] {
        let i = ((y * w + x) * 3) as usize;
        [rgb[i], rgb[i + 1], rgb[i + 2]]
    }

    #[test]
    fn a_frame_is_width_by_height_rgb_and_changes_with_the_pose() {
        let mut env = PegInHole::new(PegEnvConfig::default(), 3).unwrap();
        env.reset(11);
        let start = Frame::capture(&env, None);
        let v = view();
        let a = v.render_rgb(&start).unwrap();
        assert_eq!(a.len(), 240 * 200 * 3);
        // Not blank: the grey block and the blue peg are there.
        assert!(a.chunks(3).any(|p| p[0] < 200 && p[2] > p[0] + 40), "no blue pixel");
        let action = PegAction::uniform(1.0);
        let mut last = None;
        for _ in 0..5 {
            last = Some(env.step(&action).unwrap().info);
        }
        let moved = Frame::capture(&env, last.as_ref().map(|i| (i, &action)));
        assert_eq!(moved.stiffness, Some([1.0; 3]));
        assert!(moved.caption.starts_with("step 5"), "{}", moved.caption);
        let b = v.render_rgb(&moved).unwrap();
        assert_ne!(a, b);
        // The top-left corner is background.
        assert_eq!(pixel(&a, 240, 0, 0), [255, 255, 255]);
    }

    #[test]
    fn contact_points_and_force_are_drawn_red() {
        let g = GeometryConfig::default();
        let mut frame = Frame {
            pose: PegPose::upright(parry3d_f64::math::Vector::new(0.0, 0.0, -10.0)),
            contacts: vec![],
            force_n: [0.0; 3],
            stiffness: Some([1.0, 2.0, 3.0]),
            depth_mm: 10.0,
            caption: "test".into(),
        };
        let v = SideView::new(g, 30.0, (240, 200)).unwrap();
        let red =
            |rgb: &[u8]| rgb.chunks(3).filter(|p| p[0] > 200 && p[1] < 60 && p[2] < 60).count();
        let none = red(&v.render_rgb(&frame).unwrap());
        frame.force_n = [0.0, 0.0, 8.0];
        let with_force = red(&v.render_rgb(&frame).unwrap());
        assert!(with_force > none + 20, "arrow: {none} → {with_force} red pixels");
    }

    #[test]
    fn sizes_outside_the_range_are_refused_naming_it() {
        let e = SideView::new(GeometryConfig::default(), 30.0, (100, 480)).unwrap_err();
        assert!(e.to_string().contains("width must be in [160, 4096]"), "{e}");
        let e = SideView::new(GeometryConfig::default(), 30.0, (480, 5000)).unwrap_err();
        assert!(e.to_string().contains("height"), "{e}");
    }

    #[test]
    fn a_gif_has_one_image_per_frame() {
        let mut env = PegInHole::new(PegEnvConfig::default(), 1).unwrap();
        env.reset(2);
        let action = PegAction::uniform(2.0);
        let mut frames = vec![Frame::capture(&env, None)];
        for _ in 0..3 {
            let info = env.step(&action).unwrap().info;
            frames.push(Frame::capture(&env, Some((&info, &action))));
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("episode.gif");
        view().write_gif(&frames, 100, &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[..6], b"GIF89a");
        // One image descriptor (0x2C after a graphic control extension's terminator) a frame.
        let images = bytes.windows(2).filter(|w| w == &[0x00, 0x2C]).count();
        assert!(images >= frames.len(), "{images} image descriptors for {} frames", frames.len());
        assert!(view().write_gif(&[], 100, &path).unwrap_err().to_string().contains("no frames"));
        let png = dir.path().join("frame.png");
        view().write_png(&frames[3], &png).unwrap();
        assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    }
}
