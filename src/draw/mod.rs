//! Drawing, below every layer that draws: the fonts, the line figures of panels
//! ([`chart`]), the heat maps ([`heat`]) and their writing as PNG and SVG. It knows nothing
//! of experiments or records; the figures made of those are `experiment::plot`'s and
//! `report`'s.
//!
//! Every figure is written twice, `<stem>.png` and `<stem>.svg`: the suffix is appended to
//! the whole file name of `out_stem`, so a stem such as `figs/fig9.sarsa` keeps its dot.
//! The folder must exist (see [`crate::io::create_dir_all`]). Both files are drawn to
//! temporary siblings ([`crate::io::TEMP_PREFIX`]) and renamed into place, the SVG first and
//! the PNG only after it, so a failure while drawing or writing leaves neither a partial
//! file, nor a temporary one, nor a lone new file (a previous pair, if any, stays).
//!
//! Text is rendered with the DejaVu Sans font embedded in the binary (crate `dejavu`),
//! registered with plotters as the `sans-serif` family ([`register_fonts`]), so figures
//! render the same on a machine without any system fonts. In the SVG the text stays text,
//! with `font-family="sans-serif"`.

pub mod chart;
pub mod heat;

pub use chart::{FONT_FAMILY, figure_paths, register_fonts};
pub use heat::{HeatCell, HeatMap, HeatPanel, Outline, heat_map_figure};
