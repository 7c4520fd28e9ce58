//! What a run records, and the one reader and writer of every CSV of records.
//!
//! The rows of `episodes.csv` and `steps.csv` ([`EpisodeRecord`], [`StepRecord`]) are what
//! figures and statistics read; [`TraceRecord`] is a row of the within-step trace
//! (`trace.csv`). Every table of rows pegrl writes — these, `sweep.csv`, `held_out.csv`,
//! `robustness.csv` and `table3.csv` — is written by [`csv_bytes`] under its header, and
//! every one it reads back is read by [`parse_csv`], which refuses another header and a
//! file without rows; [`require_finite`] and [`require_rows`] are the finiteness and
//! row-count checks of the readers (docs/file-formats.md). A table pegrl reads back is a
//! [`Table`]: its header, the name of a row, and the checks of its rows, once; writing and
//! reading it are the trait's (`table3.csv`, written for people, is never read back).

use crate::config::ExperimentConfig;
use crate::env::Outcome;
use crate::env::peg::PegAction;
use crate::error::{Error, Result};
use crate::io::write_atomic;
use crate::store::layout::{CONFIG, EPISODES};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One row of `episodes.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Episode number, from 1.
    pub episode: usize,
    /// Cumulative reward of the episode.
    pub reward: f64,
    /// Adjustment steps taken.
    pub steps: usize,
    /// Final insertion depth, mm.
    pub depth_mm: f64,
    /// Whether the episode succeeded.
    pub success: bool,
    /// Largest compensated contact force magnitude seen in the episode, N.
    pub max_force_n: f64,
    /// How the episode ended.
    pub outcome: Outcome,
}

/// One row of `steps.csv`: the state after an adjustment step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// Episode number, from 1.
    pub episode: usize,
    /// Adjustment step within the episode, from 1.
    pub step: usize,
    /// Insertion depth after the step, mm.
    pub depth_mm: f64,
    /// Compensated contact force in the hole frame, N.
    pub fx: f64,
    /// See `fx`.
    pub fy: f64,
    /// See `fx`.
    pub fz: f64,
    /// Compensated contact torque about the hole-frame axes at the sensor, N·m.
    pub mx: f64,
    /// See `mx`.
    pub my: f64,
    /// Peg tilt about the hole-frame x axis, degrees.
    pub theta_x_deg: f64,
    /// Peg tilt about the hole-frame y axis, degrees.
    pub theta_y_deg: f64,
    /// The stiffness action's K1 (x, y), N/mm; empty for a position action.
    pub k1: Option<f64>,
    /// The stiffness action's K2 (z), N/mm; empty for a position action.
    pub k2: Option<f64>,
    /// The stiffness action's K3 (rotation about x and y), N·m/rad; empty for a position
    /// action.
    pub k3: Option<f64>,
    /// The position action's displacement along x, mm; empty for a stiffness action.
    pub dx_mm: Option<f64>,
    /// Reward of the step.
    pub reward: f64,
    /// How long the step lasted, s: inner cycles × the inner period.
    pub duration_s: f64,
    /// Whether the step came to rest by the settling rule; false for a settled step cut at
    /// `control.settle.max_duration_s` or by the failure force, whose state was read in
    /// motion. Always true for the fixed slices of the fast-arm overlay.
    pub settled: bool,
}

impl StepRecord {
    /// The action columns of `action`: `(k1, k2, k3, dx_mm)`, the other kind's empty.
    pub fn action_columns(action: &PegAction) -> [Option<f64>; 4] {
        match *action {
            PegAction::Stiffness { k_xy, k_z, k_rot } => [Some(k_xy), Some(k_z), Some(k_rot), None],
            PegAction::PositionX { dx_mm } => [None, None, None, Some(dx_mm)],
        }
    }

    /// The action the step applied, from its columns: `None` only for a row
    /// [`Table::check`] refuses (neither kind's columns, or both).
    pub fn action(&self) -> Option<PegAction> {
        match (self.k1, self.k2, self.k3, self.dx_mm) {
            (Some(k_xy), Some(k_z), Some(k_rot), None) => {
                Some(PegAction::Stiffness { k_xy, k_z, k_rot })
            }
            (None, None, None, Some(dx_mm)) => Some(PegAction::PositionX { dx_mm }),
            _ => None,
        }
    }

    /// The stiffness [K1, K2, K3] of a stiffness action; `None` for a position action.
    pub fn stiffness(&self) -> Option<[f64; 3]> {
        Some([self.k1?, self.k2?, self.k3?])
    }
}

/// What a `steps.csv` of a pegrl that wrote each action as text is refused with: the text
/// was rounded (to 4 decimals for DDPG's stiffness), so it cannot be read as the action.
const TEXT_ACTIONS: &str = "column `action` holds each action as text, as an older pegrl \
    wrote it (rounded); this pegrl records actions as numbers, in the columns k1, k2, k3 (a \
    stiffness) or dx_mm (a move along x), and reads no other: run the experiment again";

/// The header of `episodes.csv`: the fields of [`EpisodeRecord`].
pub const EPISODES_HEADER: [&str; 7] =
    ["episode", "reward", "steps", "depth_mm", "success", "max_force_n", "outcome"];

/// The header of `steps.csv`: the fields of [`StepRecord`].
pub const STEPS_HEADER: [&str; 17] = [
    "episode",
    "step",
    "depth_mm",
    "fx",
    "fy",
    "fz",
    "mx",
    "my",
    "theta_x_deg",
    "theta_y_deg",
    "k1",
    "k2",
    "k3",
    "dx_mm",
    "reward",
    "duration_s",
    "settled",
];

/// One row of `trace.csv`: one inner cycle of the traced episode of `pegrl run
/// --trace-episode`, what the admittance commanded and where the robot went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceRecord {
    /// Episode number, from 1.
    pub episode: usize,
    /// Adjustment step within the episode, from 1.
    pub step: usize,
    /// Inner cycle within the step, from 1.
    pub cycle: usize,
    /// Time since the adjustment step began, s.
    pub time_s: f64,
    /// Time since the episode began, s: the steps' durations end to end.
    pub t_s: f64,
    /// Insertion depth after the cycle, mm.
    pub depth_mm: f64,
    /// Compensated contact force of the last contact evaluation, hole frame, N.
    pub fx_n: f64,
    /// See `fx_n`.
    pub fy_n: f64,
    /// See `fx_n`.
    pub fz_n: f64,
    /// Compensated contact torque about the tip (the compliance centre), N·m.
    pub mx_nm: f64,
    /// See `mx_nm`.
    pub my_nm: f64,
    /// Commanded displacement from the episode's start pose, mm.
    pub command_x_mm: f64,
    /// See `command_x_mm`.
    pub command_y_mm: f64,
    /// See `command_x_mm`; negative is into the hole.
    pub command_z_mm: f64,
    /// Commanded rotation about the hole-frame x axis from the start pose, degrees.
    pub command_rx_deg: f64,
    /// See `command_rx_deg`, about y.
    pub command_ry_deg: f64,
    /// The robot's displacement from the start pose, mm.
    pub robot_x_mm: f64,
    /// See `robot_x_mm`.
    pub robot_y_mm: f64,
    /// See `robot_x_mm`; negative is into the hole.
    pub robot_z_mm: f64,
    /// The robot's rotation about x from the start pose, degrees.
    pub robot_rx_deg: f64,
    /// See `robot_rx_deg`, about y.
    pub robot_ry_deg: f64,
    /// The robot's translation speed, the norm of its x, y, z velocity, mm/s.
    pub robot_speed_mm_s: f64,
    /// Contact points at the last contact evaluation.
    pub contact_points: usize,
    /// Whether the contact was evaluated in this cycle (every cycle of a fixed slice; only
    /// where it can matter in a settled step's closed form).
    pub evaluated: bool,
}

/// The header of `trace.csv`: the fields of [`TraceRecord`].
pub const TRACE_HEADER: [&str; 24] = [
    "episode",
    "step",
    "cycle",
    "time_s",
    "t_s",
    "depth_mm",
    "fx_n",
    "fy_n",
    "fz_n",
    "mx_nm",
    "my_nm",
    "command_x_mm",
    "command_y_mm",
    "command_z_mm",
    "command_rx_deg",
    "command_ry_deg",
    "robot_x_mm",
    "robot_y_mm",
    "robot_z_mm",
    "robot_rx_deg",
    "robot_ry_deg",
    "robot_speed_mm_s",
    "contact_points",
    "evaluated",
];

/// Write `trace.csv` at `path`.
pub fn write_trace(path: &Path, rows: &[TraceRecord]) -> Result<()> {
    TraceRecord::write(rows, path)
}

/// A CSV table of rows pegrl writes and reads back: its header, what one row is called in
/// errors, and the checks of the rows read. Writing ([`Table::csv`], [`Table::write`]) and
/// reading ([`Table::parse`], [`Table::read`]: the header exactly, at least one row, then
/// [`Table::check`]) are the same for every table.
pub trait Table: Serialize + DeserializeOwned {
    /// The header: the fields of a row, in order.
    const HEADER: &'static [&'static str];
    /// What one row is, in errors (`episode`).
    const ROW: &'static str;

    /// `Ok` when `rows`, read from `path` under the right header, are rows pegrl writes;
    /// else the error naming the file, the row and the field.
    fn check(rows: &[Self], path: &Path) -> Result<()>;

    /// The CSV bytes of `rows` under [`Table::HEADER`]; `path` only names the file in errors.
    fn csv(rows: &[Self], path: &Path) -> Result<Vec<u8>> {
        csv_bytes(path, Self::HEADER, rows)
    }

    /// Write [`Table::csv`] to `path`, atomically.
    fn write(rows: &[Self], path: &Path) -> Result<()> {
        write_atomic(path, &Self::csv(rows, path)?)
    }

    /// The checked rows of the bytes of a file; `path` only names it in errors.
    fn parse(bytes: &[u8], path: &Path) -> Result<Vec<Self>> {
        let rows = parse_csv(bytes, path, Self::HEADER, Self::ROW)?;
        Self::check(&rows, path)?;
        Ok(rows)
    }

    /// [`Table::parse`] of the file at `path`.
    fn read(path: &Path) -> Result<Vec<Self>> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Self::parse(&bytes, path)
    }
}

impl Table for TraceRecord {
    const HEADER: &'static [&'static str] = &TRACE_HEADER;
    const ROW: &'static str = "inner cycle";

    /// A trace is read by people and notebooks, never by pegrl: the header and the
    /// fields' types are all a reader of it can ask.
    fn check(_: &[Self], _: &Path) -> Result<()> {
        Ok(())
    }
}

/// The CSV bytes of `header` and then one line per row; `path` only names the file in
/// errors. Rows are structs whose fields are the header's columns, in order, or lists of
/// cells.
pub fn csv_bytes<T: Serialize>(path: &Path, header: &[&str], rows: &[T]) -> Result<Vec<u8>> {
    let failed = |e: csv::Error| Error::format(path, e.to_string());
    let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
    w.write_record(header).map_err(failed)?;
    for r in rows {
        w.serialize(r).map_err(failed)?;
    }
    w.into_inner().map_err(|e| Error::format(path, e.to_string()))
}

/// Write `episodes.csv` at `path`: the file every run folder holds and Table 3 reads, as
/// any recorder of episodes (pegrl's own runs, a Python training loop) should write it.
pub fn write_episodes(path: &Path, rows: &[EpisodeRecord]) -> Result<()> {
    EpisodeRecord::write(rows, path)
}

/// Write `steps.csv` at `path`.
pub fn write_steps(path: &Path, rows: &[StepRecord]) -> Result<()> {
    StepRecord::write(rows, path)
}

/// The rows of a CSV file with exactly `header`, at least one; `path` only names the file
/// in errors and `what` a row (`episode`).
pub fn parse_csv<T: DeserializeOwned>(
    bytes: &[u8],
    path: &Path,
    header: &[&str],
    what: &str,
) -> Result<Vec<T>> {
    let expected = header.join(",");
    if bytes.is_empty() {
        return Err(Error::format(
            path,
            format!(
                "the file is empty (0 bytes); expected the header `{expected}` and one row per {what}"
            ),
        ));
    }
    let mut r = csv::Reader::from_reader(bytes);
    let found = r.headers().map_err(|e| Error::format(path, e.to_string()))?.clone();
    if found.iter().ne(header.iter().copied()) {
        return Err(Error::format(
            path,
            format!(
                "the header must be `{expected}`, got `{}`",
                found.iter().collect::<Vec<_>>().join(",")
            ),
        ));
    }
    let rows: Vec<T> = r
        .deserialize()
        .enumerate()
        .map(|(i, row)| row.map_err(|e| Error::format(path, format!("row {}: {e}", i + 1))))
        .collect::<Result<_>>()?;
    if rows.is_empty() {
        return Err(Error::format(
            path,
            format!("the header `{expected}` and no {what} rows: expected at least one"),
        ));
    }
    Ok(rows)
}

/// `Ok` when every named value of row `row` (from 1) is finite, else the error naming the
/// file, the row and the first field that is not.
pub fn require_finite(path: &Path, row: usize, values: &[(&str, f64)]) -> Result<()> {
    match values.iter().find(|(_, v)| !v.is_finite()) {
        None => Ok(()),
        Some((name, v)) => Err(Error::format(
            path,
            format!("row {row}: field `{name}` is {v}, not a finite number"),
        )),
    }
}

/// `Ok` when the file at `path` holds the `expected` rows that `source` says it should
/// (`<config.toml> says run.episodes = 30`), else [`rows_mismatch`]: a file cut at a line
/// boundary is refused, not read as a shorter one.
pub fn require_rows(
    path: &Path,
    found: usize,
    expected: usize,
    what: &str,
    source: &str,
) -> Result<()> {
    if found == expected { Ok(()) } else { Err(rows_mismatch(path, found, what, source)) }
}

/// The refusal of a file at `path` of `found` `what` rows that are not those `source` says.
pub fn rows_mismatch(path: &Path, found: usize, what: &str, source: &str) -> Error {
    Error::format(
        path,
        format!("{found} {what} rows, but {source}: the file is incomplete or not this run's"),
    )
}

/// Read `episodes.csv` ([`parse_episodes`]), and when the run folder holding it has its
/// `config.toml`, check that it holds exactly that configuration's `run.episodes` rows: a
/// file cut at a line boundary is refused, not read as a shorter run.
///
/// # Errors
/// [`Error::Io`] or [`Error::Format`] naming the file: what [`parse_episodes`] refuses, an
/// invalid `config.toml` beside it, or another row count than the configuration's.
pub fn read_episodes(path: &Path) -> Result<Vec<EpisodeRecord>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let rows = parse_episodes(&bytes, path)?;
    let config_path = path.with_file_name(CONFIG);
    if config_path.is_file() {
        let expected = ExperimentConfig::load(&config_path)?.run.episodes;
        let source = format!("{} says run.episodes = {expected}", config_path.display());
        require_rows(path, rows.len(), expected, "episode", &source)?;
    }
    Ok(rows)
}

/// Parse the bytes of an `episodes.csv`; `path` only names the file in errors.
///
/// The header is the one pegrl writes, and there is at least one row. Row i (from 1) is
/// episode i, with a finite reward, depth and largest force (≥ 0), at least one step, and
/// `success` true exactly when the outcome is `success`.
///
/// # Errors
/// [`Error::Format`] naming the file, the row and the field.
pub fn parse_episodes(bytes: &[u8], path: &Path) -> Result<Vec<EpisodeRecord>> {
    EpisodeRecord::parse(bytes, path)
}

impl Table for EpisodeRecord {
    const HEADER: &'static [&'static str] = &EPISODES_HEADER;
    const ROW: &'static str = "episode";

    /// What [`parse_episodes`] says.
    fn check(rows: &[Self], path: &Path) -> Result<()> {
        for (i, e) in rows.iter().enumerate() {
            let row = |message: String| Error::format(path, format!("row {}: {message}", i + 1));
            if e.episode != i + 1 {
                return Err(row(format!("field `episode` is {}, expected {}", e.episode, i + 1)));
            }
            let values =
                [("reward", e.reward), ("depth_mm", e.depth_mm), ("max_force_n", e.max_force_n)];
            require_finite(path, i + 1, &values)?;
            if e.max_force_n < 0.0 {
                return Err(row(format!("field `max_force_n` is {}, must be ≥ 0", e.max_force_n)));
            }
            if e.steps == 0 {
                return Err(row("field `steps` is 0: an episode has at least one step".into()));
            }
            if e.success != (e.outcome == Outcome::Success) {
                return Err(row(format!(
                    "field `success` is {} but `outcome` is {}",
                    e.success,
                    e.outcome.as_str()
                )));
            }
        }
        Ok(())
    }
}

/// Read `steps.csv` ([`parse_steps`]), and when the run folder holding it has its
/// `episodes.csv`, check that every episode has exactly the steps that file gives it: a
/// file cut short is refused, not drawn as a shorter trajectory.
///
/// # Errors
/// [`Error::Io`] or [`Error::Format`] naming the file: what [`parse_steps`] refuses, what
/// [`read_episodes`] refuses for the `episodes.csv` beside it, or steps that disagree with
/// it.
pub fn read_steps(path: &Path) -> Result<Vec<StepRecord>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let rows = parse_steps(&bytes, path)?;
    let episodes_path = path.with_file_name(EPISODES);
    if episodes_path.is_file() {
        let episodes = read_episodes(&episodes_path)?;
        let expected: usize = episodes.iter().map(|e| e.steps).sum();
        let mismatch = episodes
            .iter()
            .find(|e| rows.iter().filter(|s| s.episode == e.episode).count() != e.steps);
        let which = mismatch.map_or(String::new(), |e| {
            format!(" (episode {} should have {} steps)", e.episode, e.steps)
        });
        let source = format!("{} gives {expected}{which}", episodes_path.display());
        if mismatch.is_some() {
            return Err(rows_mismatch(path, rows.len(), "step", &source));
        }
        require_rows(path, rows.len(), expected, "step", &source)?;
    }
    Ok(rows)
}

/// Parse the bytes of a `steps.csv`; `path` only names the file in errors.
///
/// The header is the one pegrl writes, and there is at least one row. Episodes start at 1
/// and never decrease; within an episode the steps count 1, 2, 3 …; every number is
/// finite, and every step lasted a positive time.
///
/// # Errors
/// [`Error::Format`] naming the file, the row and the field.
pub fn parse_steps(bytes: &[u8], path: &Path) -> Result<Vec<StepRecord>> {
    StepRecord::parse(bytes, path)
}

impl Table for StepRecord {
    const HEADER: &'static [&'static str] = &STEPS_HEADER;
    const ROW: &'static str = "step";

    /// [`Table::parse`], after refusing a file of actions as text by its `action` column,
    /// naming that column, which the header check alone would refuse without saying why.
    fn parse(bytes: &[u8], path: &Path) -> Result<Vec<Self>> {
        let header = bytes.split(|b| *b == b'\n').next().unwrap_or_default();
        if String::from_utf8_lossy(header).trim_end().split(',').any(|c| c == "action") {
            return Err(Error::format(path, TEXT_ACTIONS));
        }
        let rows = parse_csv(bytes, path, Self::HEADER, Self::ROW)?;
        Self::check(&rows, path)?;
        Ok(rows)
    }

    /// What [`parse_steps`] says.
    fn check(rows: &[Self], path: &Path) -> Result<()> {
        let mut previous: Option<&StepRecord> = None;
        for (i, s) in rows.iter().enumerate() {
            let row = |message: String| Error::format(path, format!("row {}: {message}", i + 1));
            let expected = match previous {
                Some(p) if p.episode == s.episode => (p.episode, p.step + 1),
                Some(p) if s.episode > p.episode => (s.episode, 1),
                Some(p) => {
                    return Err(row(format!(
                        "field `episode` is {} after {}: episodes never decrease",
                        s.episode, p.episode
                    )));
                }
                None => (s.episode.max(1), 1),
            };
            if (s.episode, s.step) != expected {
                return Err(row(format!(
                    "episode {} step {}, expected episode {} step {} (episodes from 1, steps 1, 2, \
                 3 … within each)",
                    s.episode, s.step, expected.0, expected.1
                )));
            }
            let values = [
                ("depth_mm", s.depth_mm),
                ("fx", s.fx),
                ("fy", s.fy),
                ("fz", s.fz),
                ("mx", s.mx),
                ("my", s.my),
                ("theta_x_deg", s.theta_x_deg),
                ("theta_y_deg", s.theta_y_deg),
                ("reward", s.reward),
                ("duration_s", s.duration_s),
            ];
            require_finite(path, i + 1, &values)?;
            if s.action().is_none() {
                return Err(row(
                    "the action is k1, k2 and k3 (a stiffness) or dx_mm (a move along x), \
                     the other columns empty"
                        .to_string(),
                ));
            }
            let action = [("k1", s.k1), ("k2", s.k2), ("k3", s.k3), ("dx_mm", s.dx_mm)];
            let given: Vec<(&str, f64)> =
                action.iter().filter_map(|(name, v)| v.map(|v| (*name, v))).collect();
            require_finite(path, i + 1, &given)?;
            if s.duration_s <= 0.0 {
                return Err(row(format!(
                    "field `duration_s` is {}: a step lasts at least one inner cycle",
                    s.duration_s
                )));
            }
            previous = Some(s);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outcomes_are_written_to_csv_under_their_names() {
        let all = [Outcome::Success, Outcome::ForceLimit, Outcome::Bottomed, Outcome::StepLimit];
        for outcome in all {
            let mut writer = csv::WriterBuilder::new().has_headers(false).from_writer(vec![]);
            writer.serialize([outcome]).unwrap();
            let written = String::from_utf8(writer.into_inner().unwrap()).unwrap();
            assert_eq!(written.trim_end(), outcome.as_str());
        }
        let names: Vec<_> = all.iter().map(|o| o.as_str()).collect();
        assert_eq!(names, ["success", "force_limit", "bottomed", "step_limit"]);
    }

    /// The headers written are the fields serde names, so the one writer gives the bytes a
    /// writer deriving its header would.
    #[test]
    fn the_headers_are_the_records_fields() {
        let derived = |row: &dyn erased::Row| row.header();
        let e = EpisodeRecord {
            episode: 1,
            reward: -1.5,
            steps: 3,
            depth_mm: 31.0,
            success: true,
            max_force_n: 2.0,
            outcome: Outcome::Success,
        };
        assert_eq!(derived(&e), EPISODES_HEADER.join(","));
        let s = step(PegAction::Stiffness { k_xy: 1.0, k_z: 1.0, k_rot: 1.0 });
        assert_eq!(derived(&s), STEPS_HEADER.join(","));
        let t = TraceRecord {
            episode: 1,
            step: 1,
            cycle: 1,
            time_s: 0.0005,
            t_s: 0.0005,
            depth_mm: 0.0,
            fx_n: 0.0,
            fy_n: 0.0,
            fz_n: 0.0,
            mx_nm: 0.0,
            my_nm: 0.0,
            command_x_mm: 0.0,
            command_y_mm: 0.0,
            command_z_mm: 0.0,
            command_rx_deg: 0.0,
            command_ry_deg: 0.0,
            robot_x_mm: 0.0,
            robot_y_mm: 0.0,
            robot_z_mm: 0.0,
            robot_rx_deg: 0.0,
            robot_ry_deg: 0.0,
            robot_speed_mm_s: 0.0,
            contact_points: 0,
            evaluated: true,
        };
        assert_eq!(derived(&t), TRACE_HEADER.join(","));
        let path = Path::new("episodes.csv");
        let bytes = csv_bytes(path, &EPISODES_HEADER, std::slice::from_ref(&e)).unwrap();
        assert_eq!(parse_episodes(&bytes, path).unwrap(), [e]);
    }

    /// The header a serde CSV writer derives for a row.
    mod erased {
        pub trait Row {
            fn header(&self) -> String;
        }
        impl<T: serde::Serialize> Row for T {
            fn header(&self) -> String {
                let mut w = csv::Writer::from_writer(Vec::new());
                w.serialize(self).unwrap();
                let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
                text.lines().next().unwrap().to_string()
            }
        }
    }

    fn step(action: PegAction) -> StepRecord {
        let [k1, k2, k3, dx_mm] = StepRecord::action_columns(&action);
        StepRecord {
            episode: 1,
            step: 1,
            depth_mm: 1.0,
            fx: 0.0,
            fy: 0.0,
            fz: 0.0,
            mx: 0.0,
            my: 0.0,
            theta_x_deg: 0.0,
            theta_y_deg: 0.0,
            k1,
            k2,
            k3,
            dx_mm,
            reward: 0.0,
            duration_s: 0.04,
            settled: true,
        }
    }

    #[test]
    fn actions_are_numbers_read_back_exactly_and_text_actions_are_refused() {
        let path = Path::new("run/steps.csv");
        // A DDPG stiffness that 4 decimals would round, and a move along x.
        let actions = [
            PegAction::Stiffness { k_xy: 0.123_456_789, k_z: 3.999_999_9, k_rot: 1.0 / 3.0 },
            PegAction::PositionX { dx_mm: -0.25 },
        ];
        for action in actions {
            let row = step(action);
            let bytes = StepRecord::csv(std::slice::from_ref(&row), path).unwrap();
            let back = parse_steps(&bytes, path).unwrap();
            assert_eq!(back, [row]);
            assert_eq!(back[0].action(), Some(action));
        }
        // Both kinds of action in one row, or neither: refused, naming the row.
        let mut both = step(actions[0]);
        both.dx_mm = Some(1.0);
        let mut neither = step(actions[1]);
        neither.dx_mm = None;
        for row in [both, neither] {
            let bytes = csv_bytes(path, &STEPS_HEADER, &[row]).unwrap();
            let e = parse_steps(&bytes, path).unwrap_err().to_string();
            assert!(e.contains("row 1") && e.contains("dx_mm"), "{e}");
        }
        // A file of an older pegrl, its action as text in one column.
        let old = "episode,step,depth_mm,fx,fy,fz,mx,my,theta_x_deg,theta_y_deg,action,reward,\
                   duration_s,settled\n1,1,1,0,0,0,0,0,0,0,0.1235;4.0000;0.3333,0,0.04,true\n";
        let e = parse_steps(old.as_bytes(), path).unwrap_err().to_string();
        assert!(e.contains("run/steps.csv") && e.contains("column `action`"), "{e}");
        assert!(e.contains("k1, k2, k3") && e.contains("dx_mm"), "{e}");
    }
}
