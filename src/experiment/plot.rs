//! The paper's figures, drawn with plotters: per-episode results (Figs 7, 8, 9, 12), their
//! mean across seeds with a bootstrap band, the force and depth trajectory of one episode,
//! the inner cycles of a traced episode, and the gravity-compensation check (Fig. 11).
//!
//! Each is a [`crate::draw`] figure built from the records: how it is written (a PNG and an
//! SVG, atomically, in the embedded font) is that layer's.

use crate::draw::chart::{Band, Drawing, Figure, Line, Markers, Panel, Shape};
use crate::error::Result;
use crate::store::policy::ScheduleBin;
use crate::store::record::{EpisodeRecord, StepRecord, TraceRecord};
use plotters::style::full_palette::{BLUE_700, GREEN_700, GREY_500, ORANGE_800};
use plotters::style::{BLACK, RED};
use std::path::Path;

/// Pixel size of the three-panel figures ([`episode_figure`], [`aggregate_figure`]).
pub const EPISODE_FIGURE_SIZE: (u32, u32) = (1200, 1000);

/// Pixel size of the two-panel figures ([`trajectory_figure`], [`calibration_figure`]).
pub const TWO_PANEL_FIGURE_SIZE: (u32, u32) = (1200, 800);

/// The success depth drawn in the depth panels by the functions that do not take one:
/// docs/model.md §1, h > 30 mm. Use the `*_with_success_depth` variants for other task configs.
pub const SUCCESS_DEPTH_MM: f64 = 30.0;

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
    let panel = |caption: &str, y_label: &str, quantity: Quantity| {
        let point = |r: &EpisodeRecord| (r.episode as f64, quantity.of(r));
        let pick = |ok: bool| records.iter().filter(|r| r.success == ok).map(point).collect();
        let mut panel = Panel::new(caption, "Episode", y_label);
        panel.lines.push(Line::plain("", GREY_500, records.iter().map(point).collect()));
        panel.markers.push(Markers::new("successful episode", BLUE_700, Shape::Dot, pick(true)));
        panel.markers.push(Markers::new("failed episode", RED, Shape::Cross, pick(false)));
        panel
    };
    write_episode_panels(title, out_stem, success_depth_mm, panel)
}

/// A quantity of the per-episode panels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Cumulative reward of the episode.
    Reward,
    /// Adjustment steps of the episode.
    Steps,
    /// Final insertion depth, mm.
    Depth,
}

impl Quantity {
    /// The three, in the order of the panels.
    pub const ALL: [Quantity; 3] = [Quantity::Reward, Quantity::Steps, Quantity::Depth];

    /// Its value in `record`.
    pub fn of(self, record: &EpisodeRecord) -> f64 {
        match self {
            Quantity::Reward => record.reward,
            Quantity::Steps => record.steps as f64,
            Quantity::Depth => record.depth_mm,
        }
    }
}

/// The paper's three per-episode panels (Figs 7, 8, 9, 12) — (a) cumulative reward, (b)
/// adjustment steps, (c) insertion depth with the success depth — each drawn by `panel`
/// from its caption, axis label and quantity, in that order.
fn write_episode_panels(
    title: &str,
    out_stem: &Path,
    success_depth_mm: f64,
    mut panel: impl FnMut(&str, &str, Quantity) -> Panel,
) -> Result<()> {
    let reward =
        panel("(a) Cumulative reward in each episode", "Cumulative reward", Quantity::Reward);
    let steps = panel("(b) Adjustment steps in each episode", "Adjustment steps", Quantity::Steps);
    let mut depth =
        panel("(c) Insertion depth in each episode", "Insertion depth (mm)", Quantity::Depth);
    depth.set_success_depth(success_depth_mm);
    let figure = Figure {
        title: title.to_string(),
        size: EPISODE_FIGURE_SIZE,
        panels: vec![reward, steps, depth],
    };
    figure.write(out_stem)
}

/// The mean over several runs (one per seed) of each [`Quantity`] per episode, with its
/// interval: element i of a band is `(mean, lo, hi)` of episode i + 1 (the statistics are
/// the caller's; `report` draws 95 % percentile bootstrap intervals).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EpisodeBands {
    /// Runs averaged.
    pub seeds: usize,
    /// The bands of [`Quantity::ALL`], in that order.
    pub bands: [Vec<(f64, f64, f64)>; 3],
}

/// The three panels of [`episode_figure`] for several runs: the mean over the runs per
/// episode with its interval shaded, from `bands`. Writes `<out_stem>.png` (1200 × 1000 px)
/// and `.svg`, with the success depth line at `success_depth_mm` (none if it is not
/// finite).
pub fn aggregate_figure(
    bands: &EpisodeBands,
    title: &str,
    out_stem: &Path,
    success_depth_mm: f64,
) -> Result<()> {
    let panel = |caption: &str, y_label: &str, quantity: Quantity| {
        let band = &bands.bands[Quantity::ALL.iter().position(|q| *q == quantity).unwrap_or(0)];
        let x = |i: usize| (i + 1) as f64;
        let mean = band.iter().enumerate().map(|(i, &(m, _, _))| (x(i), m)).collect();
        let area = band.iter().enumerate().map(|(i, &(_, lo, hi))| (x(i), lo, hi)).collect();
        let mut panel = Panel::new(caption, "Episode", y_label);
        panel.bands.push(Band { label: "95 % bootstrap interval".into(), color: BLUE_700, area });
        let label = format!("mean of {} seeds", bands.seeds);
        panel.lines.push(Line::with_dots(&label, BLUE_700, mean));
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

/// Pixel size of the four-panel figure of a traced episode ([`trace_figure`]).
pub const TRACE_FIGURE_SIZE: (u32, u32) = (1200, 1300);

/// Points drawn per series of [`trace_figure`] at most: about two per pixel column, so the
/// SVG of an episode of 10⁵ inner cycles stays small while every peak is still drawn.
const TRACE_POINTS: usize = 2400;

/// `points` (in x order) thinned to at most `most` by keeping, of each of `most / 2` runs
/// of consecutive points, the lowest and the highest in their order: the envelope a line
/// of that many points draws at this width, extremes included (an overshoot or a bounce
/// is never smoothed away).
fn envelope(points: Vec<(f64, f64)>, most: usize) -> Vec<(f64, f64)> {
    let buckets = most / 2;
    if points.len() <= most || buckets == 0 {
        return points;
    }
    let size = points.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets);
    for chunk in points.chunks(size) {
        let by_y = |a: &&(f64, f64), b: &&(f64, f64)| a.1.total_cmp(&b.1);
        let lo = chunk.iter().enumerate().min_by(|a, b| by_y(&a.1, &b.1)).map(|(i, _)| i);
        let hi = chunk.iter().enumerate().max_by(|a, b| by_y(&a.1, &b.1)).map(|(i, _)| i);
        if let (Some(lo), Some(hi)) = (lo, hi) {
            let (first, second) = if lo <= hi { (lo, hi) } else { (hi, lo) };
            out.push(chunk[first]);
            if second != first {
                out.push(chunk[second]);
            }
        }
    }
    out
}

/// The inner cycles of one traced episode (`trace.csv`) against the episode's time, with
/// the boundaries of its adjustment steps: (a) the insertion depth beside the commanded and
/// the robot's descent (−z), (b) Fz and the lateral force, (c) the robot's speed, with the
/// settling threshold `settle_speed_mm_s` dashed when the steps settle (`None` for fixed
/// slices), (d) the commanded and the robot's lateral position. Rows of another episode
/// than the first row's are left out. Writes `<out_stem>.png` (1200 × 1300 px) and `.svg`.
pub fn trace_figure(
    rows: &[TraceRecord],
    title: &str,
    settle_speed_mm_s: Option<f64>,
    out_stem: &Path,
) -> Result<()> {
    let episode = rows.first().map(|r| r.episode);
    let rows: Vec<&TraceRecord> = rows.iter().filter(|r| Some(r.episode) == episode).collect();
    let series = |value: &dyn Fn(&TraceRecord) -> f64| -> Vec<(f64, f64)> {
        envelope(rows.iter().map(|r| (r.t_s, value(r))).collect(), TRACE_POINTS)
    };
    // A step ends where the next begins: its last cycle's time.
    let boundaries: Vec<f64> =
        rows.windows(2).filter(|w| w[0].step != w[1].step).map(|w| w[0].t_s).collect();
    let x_label = "Time in the episode (s)";
    let boundary = "adjustment step ends";
    let mut depth =
        Panel::new("(a) Insertion depth, commanded and robot descent", x_label, "Depth, −z (mm)");
    depth.lines = vec![
        Line::plain("commanded −z", BLUE_700, series(&|r| -r.command_z_mm)),
        Line::plain("robot −z", BLACK, series(&|r| -r.robot_z_mm)),
        Line::plain("insertion depth (over robot −z)", ORANGE_800, series(&|r| r.depth_mm)),
    ];
    let mut force = Panel::new("(b) Contact force", x_label, "Force (N)");
    force.lines = vec![
        Line::plain("Fz", BLUE_700, series(&|r| r.fz_n)),
        Line::plain("lateral |Fxy|", RED, series(&|r| r.fx_n.hypot(r.fy_n))),
    ];
    let mut speed = Panel::new("(c) Robot speed", x_label, "Speed (mm/s)");
    speed.lines = vec![Line::plain("robot speed", BLACK, series(&|r| r.robot_speed_mm_s))];
    if let Some(v) = settle_speed_mm_s {
        speed.set_reference(v, &format!("settled below {v} mm/s"));
    }
    let mut lateral = Panel::new("(d) Lateral position", x_label, "Displacement (mm)");
    lateral.lines = vec![
        Line::plain("commanded x", RED, series(&|r| r.command_x_mm)),
        Line::plain("robot x", ORANGE_800, series(&|r| r.robot_x_mm)),
        Line::plain("commanded y", BLUE_700, series(&|r| r.command_y_mm)),
        Line::plain("robot y", GREEN_700, series(&|r| r.robot_y_mm)),
    ];
    let mut panels = vec![depth, force, speed, lateral];
    for panel in &mut panels {
        panel.set_verticals(boundaries.clone(), boundary);
    }
    let figure = Figure { title: title.to_string(), size: TRACE_FIGURE_SIZE, panels };
    figure.write(out_stem)
}

/// What a learner learned: the stiffness it applies against the depth at which it chose it,
/// over the greedy episodes of `steps` (an evaluation's `steps.csv`), one panel per
/// stiffness K1 (x, y), K2 (z), K3 (rotation). `schedule`, when given, is drawn as a step:
/// SARSA's greedy stiffness per depth bin, the bins training never visited marked apart.
/// Writes `<out_stem>.png` (1200 × 1000 px) and `.svg`.
pub fn schedule_figure(
    steps: &[StepRecord],
    schedule: Option<&[ScheduleBin]>,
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
        if let Some(k) = s.stiffness() {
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
            if let Some(bins) = schedule {
                schedule_lines(&mut panel, bins);
            }
            panel
        })
        .collect();
    let figure = Figure { title: title.to_string(), size: EPISODE_FIGURE_SIZE, panels };
    figure.write(out_stem)
}

/// The greedy stiffness of each depth bin as a step: learned bins solid, and the bins
/// training never visited dashed in grey with a legend of their own, so that a tie among
/// untouched values is not read as something learned. One legend entry per kind.
fn schedule_lines(panel: &mut Panel, bins: &[ScheduleBin]) {
    let (mut learned_label, mut unvisited_label) =
        ("greedy stiffness per depth bin", "bin never visited in training");
    for bin in bins {
        let points = vec![(bin.from_mm, bin.stiffness), (bin.to_mm, bin.stiffness)];
        let line = if bin.learned {
            Line::plain(std::mem::take(&mut learned_label), ORANGE_800, points)
        } else {
            Line::dashed(std::mem::take(&mut unvisited_label), GREY_500, points)
        };
        panel.lines.push(line);
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::draw::chart::{padded, tick};
    use crate::draw::{FONT_FAMILY, figure_paths, register_fonts};
    use crate::env::Outcome;
    use plotters::style::IntoFont;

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
                k1: Some(1.0),
                k2: Some(1.0),
                k3: Some(1.0),
                dx_mm: None,
                reward: -0.1,
                duration_s: 2.5,
                settled: true,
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

    /// Bands of `runs` without resampling: the lowest and highest run per episode.
    fn min_max_bands(runs: &[Vec<EpisodeRecord>]) -> EpisodeBands {
        let band = |q: Quantity| {
            let n = runs.iter().map(Vec::len).max().unwrap_or(0);
            (0..n)
                .map(|i| {
                    let v: Vec<f64> =
                        runs.iter().filter_map(|r| r.get(i)).map(|r| q.of(r)).collect();
                    let mean = v.iter().sum::<f64>() / v.len() as f64;
                    (
                        mean,
                        v.iter().copied().fold(f64::INFINITY, f64::min),
                        v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                    )
                })
                .collect()
        };
        EpisodeBands { seeds: runs.len(), bands: Quantity::ALL.map(band) }
    }

    #[test]
    fn aggregate_figure_draws_a_band() {
        let dir = tempfile::tempdir().unwrap();
        let runs: Vec<_> = (0..4).map(|s| episodes(30 + s, s as f64 * 0.5)).collect();
        let bands = min_max_bands(&runs);
        aggregate_figure(&bands, "DDPG, 4 seeds", &dir.path().join("fig12_mean"), SUCCESS_DEPTH_MM)
            .unwrap();
        check_pair(dir.path(), "fig12_mean", (1200, 1000), "DDPG, 4 seeds");
        let svg = std::fs::read_to_string(dir.path().join("fig12_mean.svg")).unwrap();
        assert!(svg.contains("mean of 4 seeds") && svg.contains("95 % bootstrap interval"));
        assert!(svg.contains("<polygon"), "no shaded band");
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

    /// The thinned series keeps every peak and trough, in time order.
    #[test]
    fn the_envelope_keeps_the_extremes() {
        let points: Vec<(f64, f64)> = (0..10_000).map(|i| (i as f64, (i as f64).sin())).collect();
        let thin = envelope(points.clone(), 200);
        assert!(thin.len() <= 200 && thin.len() > 100, "{}", thin.len());
        assert!(thin.windows(2).all(|w| w[0].0 < w[1].0));
        let max = |p: &[(f64, f64)]| p.iter().map(|q| q.1).fold(f64::MIN, f64::max);
        let min = |p: &[(f64, f64)]| p.iter().map(|q| q.1).fold(f64::MAX, f64::min);
        assert_eq!((max(&thin), min(&thin)), (max(&points), min(&points)));
        assert_eq!(envelope(points[..150].to_vec(), 200), points[..150]);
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
        aggregate_figure(&EpisodeBands::default(), "empty", &dir.path().join("e2"), f64::NAN)
            .unwrap();
        trajectory_figure(&[], "empty", &dir.path().join("e3")).unwrap();
        calibration_figure(&[], &[], "empty", &dir.path().join("e4")).unwrap();
        let mut records = episodes(5, 0.0);
        records[2].reward = f64::NAN;
        records[3].depth_mm = f64::INFINITY;
        episode_figure(&records, "nan", &dir.path().join("e5")).unwrap();
        // Every one of the five is a whole figure of its size, titled, not only the last.
        for (stem, size, title) in [
            ("e1", EPISODE_FIGURE_SIZE, "empty"),
            ("e2", EPISODE_FIGURE_SIZE, "empty"),
            ("e3", TWO_PANEL_FIGURE_SIZE, "empty"),
            ("e4", TWO_PANEL_FIGURE_SIZE, "empty"),
            ("e5", EPISODE_FIGURE_SIZE, "nan"),
        ] {
            let (png, svg) = figure_paths(&dir.path().join(stem));
            assert_eq!(png_size(&png), size, "{stem}");
            let svg = std::fs::read_to_string(&svg).unwrap();
            assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{stem}");
            assert!(svg.contains(title), "{stem}: no title `{title}`");
        }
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

    /// A PNG that cannot be written is the file and the OS error, as every other file's
    /// write error, not plotters' debug form `ImageError(IoError(Custom {…}))`; and what is
    /// written is the whole PNG, encoded in memory, never one whose last flush failed unseen.
    #[test]
    fn a_png_is_written_whole_or_refused_naming_the_file_and_the_os_error() {
        use crate::draw::chart::{Drawing, Figure};
        use crate::error::Error;
        let dir = tempfile::tempdir().unwrap();
        register_fonts().unwrap();
        let mut panel = Panel::new("(a) a caption", "Episode", "Value");
        let wave = (0..500).map(|i| (i as f64, (i as f64 * 0.37).sin() * i as f64)).collect();
        panel.lines.push(Line::plain("wave", BLUE_700, wave));
        let figure = Figure { title: "x".into(), size: EPISODE_FIGURE_SIZE, panels: vec![panel] };
        let parent = dir.path().join("a-file");
        std::fs::write(&parent, "").unwrap();
        let e = figure.write(&parent.join("fig")).unwrap_err();
        let text = e.to_string();
        assert!(matches!(e, Error::Io { .. }), "{text}");
        assert!(text.starts_with(&format!("{}: ", parent.join("fig.png").display())), "{text}");
        assert!(text.contains("os error 20"), "{text}");
        assert!(!text.contains("ImageError") && !text.contains("Custom"), "{text}");
        // The bytes decode to the whole image.
        let png = dir.path().join("fig.png");
        let bytes = figure.render_png(&png).unwrap();
        let decoded = image::load_from_memory(&bytes).unwrap();
        assert_eq!((decoded.width(), decoded.height()), figure.size());
        figure.write(&dir.path().join("fig")).unwrap();
        assert_eq!(std::fs::read(&png).unwrap(), bytes);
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

/// One learner's budget curve ([`budget_figure`]).
#[derive(Debug, Clone, PartialEq)]
pub struct BudgetSeries {
    /// The learner's name, as the legend shows it.
    pub learner: String,
    /// Every saved policy: (training episodes, mean reward, success rate) of its evaluation.
    pub seeds: Vec<(f64, f64, f64)>,
    /// The constant compared with, as the legend shows it.
    pub constant: String,
    /// The constant's held-out mean reward.
    pub constant_reward: f64,
    /// The constant's held-out success rate.
    pub constant_success: f64,
}

/// Pixel size of the budget figure.
pub const BUDGET_FIGURE_SIZE: (u32, u32) = (1200, 900);

/// The budget curves: (a) each saved policy's mean evaluation reward, (b) its success rate
/// in %, against its training episodes; each seed a dot, the mean over seeds a line, the
/// learner's constant a dashed line of its colour. Writes `<out_stem>.png` and `.svg`.
pub fn budget_figure(series: &[BudgetSeries], out_stem: &Path) -> Result<()> {
    let colours = [BLUE_700, ORANGE_800, GREEN_700];
    let (lo, hi) = series
        .iter()
        .flat_map(|s| s.seeds.iter().map(|p| p.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    let mut panels = Vec::new();
    for (caption, y_label, pick, constant_of, scale) in [
        (
            "(a) Mean reward of each saved policy under eval, against its training episodes",
            "Mean cumulative reward",
            (|p: &(f64, f64, f64)| p.1) as fn(&(f64, f64, f64)) -> f64,
            (|s: &BudgetSeries| s.constant_reward) as fn(&BudgetSeries) -> f64,
            1.0,
        ),
        (
            "(b) Success rate of each saved policy under eval",
            "Success (%)",
            |p: &(f64, f64, f64)| p.2,
            |s: &BudgetSeries| s.constant_success,
            100.0,
        ),
    ] {
        let mut panel = Panel::new(caption, "Training episodes", y_label);
        for (s, &colour) in series.iter().zip(colours.iter().cycle()) {
            let dots: Vec<(f64, f64)> = s.seeds.iter().map(|p| (p.0, scale * pick(p))).collect();
            let mut budgets: Vec<f64> = s.seeds.iter().map(|p| p.0).collect();
            budgets.sort_by(f64::total_cmp);
            budgets.dedup();
            let means = budgets
                .iter()
                .map(|&b| {
                    let at: Vec<f64> = dots.iter().filter(|d| d.0 == b).map(|d| d.1).collect();
                    (b, at.iter().sum::<f64>() / at.len().max(1) as f64)
                })
                .collect();
            panel.markers.push(Markers::new(
                &format!("{} (each seed)", s.learner),
                colour,
                Shape::Dot,
                dots,
            ));
            panel.lines.push(Line::with_dots(&format!("{} (mean)", s.learner), colour, means));
            let c = scale * constant_of(s);
            panel.lines.push(Line::dashed(
                &format!("{}'s constant {}", s.learner, s.constant),
                colour,
                vec![(lo, c), (hi, c)],
            ));
        }
        panels.push(panel);
    }
    let figure = Figure {
        title: "Saved policies against the best constant, by training budget".to_string(),
        size: BUDGET_FIGURE_SIZE,
        panels,
    };
    figure.write(out_stem)
}
