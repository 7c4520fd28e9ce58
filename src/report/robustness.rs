//! The robustness table, the paper's robustness claims judged against it, and its figure,
//! from the evaluations of [`crate::experiment::robustness`].
//!
//! `DIR/robustness/robustness.csv`: one row per (method, factor, level), columns
//! [`ROBUSTNESS_CSV_HEADER`]. `seeds` counts the evaluations (a learner's seeds; 1 for
//! fuzzy and the constant), `episodes` their episodes; `success_rate`, `mean_steps` and
//! `mean_reward` are means over the seeds of each seed's mean. The 95 % percentile
//! bootstrap interval of the success rate and of the reward ([`TABLE_RESAMPLES`]
//! resamples) is over the seeds when there are several (`ci_over = seeds`), over the
//! episodes of the one evaluation otherwise (`ci_over = episodes`: fuzzy and the constant
//! learn nothing, so a seed adds nothing to resample).
//!
//! `robustness.md`: the table, then one row per claim of the paper with its verdict by the
//! rule [`VERDICT_RULE`]: a method's *loss* on a factor is the share of its training
//! success rate lost at its worst level outside the training distribution; a loss counts
//! against the method only where it exceeds the best constant's loss on the same starts by
//! more than [`MARGIN`], so that what every stiffness suffers (a start that no compliance
//! rescues) is not blamed on the learner. `robustness.png`/`.svg`: success rate and mean
//! reward per level, one panel per factor, one line per method.

use crate::error::{Error, Result};
use crate::experiment::files;
use crate::experiment::manifest::{self, Depends, FileEntry, FolderKind, Manifest};
use crate::experiment::robustness::{
    CONDITIONS, Condition, Evaluation, Factor, Method, ROBUSTNESS_DIR, RobustnessRun,
};
use crate::io::{write_atomic, write_atomic_with};
use crate::report::plot::{FONT_FAMILY, figure_paths, register_fonts};
use crate::report::stats::{bootstrap_ci, mean};
use crate::report::table3::{TABLE_CONFIDENCE, TABLE_RESAMPLES, bootstrap_rng};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// File name of the table inside `DIR/robustness/`.
pub const ROBUSTNESS_CSV: &str = "robustness.csv";

/// File name of the table and the verdicts as Markdown inside `DIR/robustness/`.
pub const ROBUSTNESS_MD: &str = "robustness.md";

/// Stem of the figure inside `DIR/robustness/` (`robustness.png`, `.svg`).
pub const ROBUSTNESS_FIGURE: &str = "robustness";

/// The columns of `robustness.csv`.
pub const ROBUSTNESS_CSV_HEADER: [&str; 13] = [
    "method",
    "factor",
    "level",
    "seeds",
    "episodes",
    "success_rate",
    "mean_steps",
    "mean_reward",
    "success_ci_lo",
    "success_ci_hi",
    "reward_ci_lo",
    "reward_ci_hi",
    "ci_over",
];

/// How much more of its training success than the best constant a method may lose before
/// the loss counts against it: 0.10, about 1.5 standard errors of the difference of two
/// such shares at this table's sizes (10 × 100 episodes against 100 near 50–90 %).
pub const MARGIN: f64 = 0.10;

/// The verdict rule, as `robustness.md` states it.
pub const VERDICT_RULE: &str = "A method's loss on a factor is the share of its training \
    success rate that it loses at its worst level outside the training distribution (the \
    tilt and offset levels not marked (T)): (training − worst) / training, so that a method \
    that succeeds less often to begin with cannot look robust by having less to lose. \
    SARSA's and DDPG's robustness claim holds when, on both tilt and offset, the loss \
    exceeds the best constant's loss by at most 0.10. The fuzzy claim (its effect \
    decreased) holds when, on tilt or offset, its loss exceeds 0.10 and the best constant's \
    loss by more than 0.10. A method without training successes cannot be judged, nor one \
    measured on fewer than 3 learner seeds or fewer than 50 episodes per evaluation (its own \
    or the best constant's): below that a difference of 0.10 is within the noise.";

/// The fewest seeds of a learner whose claim is judged ([`VERDICT_RULE`]).
pub const MIN_VERDICT_SEEDS: usize = 3;

/// The fewest episodes per evaluation of a method, or of the best constant, whose claim is
/// judged ([`VERDICT_RULE`]).
pub const MIN_VERDICT_EPISODES: usize = 50;

/// Bootstrap stream purposes: `ROBUSTNESS_STREAM + 8 × condition + 2 × method (+ 1 for the
/// reward)`, clear of Table 3's cells (< 500) and the aggregate figures (10 000 + …).
const ROBUSTNESS_STREAM: u64 = 20_000;

/// One row of `robustness.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobustnessRow {
    /// `sarsa`, `ddpg`, `fuzzy`, `constant` (the sweep's best).
    pub method: String,
    /// `training`, `tilt`, `offset`, `friction`, `bias`, `clearance`.
    pub factor: String,
    /// The level, e.g. `10-15`.
    pub level: String,
    /// Evaluations (seeds) averaged.
    pub seeds: usize,
    /// Episodes in all.
    pub episodes: usize,
    /// Mean over seeds of the success rate.
    pub success_rate: f64,
    /// Mean over seeds of the mean adjustment steps.
    pub mean_steps: f64,
    /// Mean over seeds of the mean cumulative reward.
    pub mean_reward: f64,
    /// 95 % bootstrap interval of `success_rate`, low end.
    pub success_ci_lo: f64,
    /// … high end.
    pub success_ci_hi: f64,
    /// 95 % bootstrap interval of `mean_reward`, low end.
    pub reward_ci_lo: f64,
    /// … high end.
    pub reward_ci_hi: f64,
    /// What the intervals resample: `seeds` or `episodes`.
    pub ci_over: String,
    /// Whether the level is inside the training distribution of the evaluated runs
    /// ([`crate::experiment::robustness::Condition::inside_training`]); not a column of the
    /// CSV: `None` for a row read from it, which then falls back on
    /// [`Condition::training`], the defaults' mark.
    #[serde(skip)]
    pub training: Option<bool>,
}

impl RobustnessRow {
    /// Whether the row's level is inside the training distribution.
    pub fn is_training(&self) -> bool {
        self.training.unwrap_or_else(|| Condition::of_key(&self.key()).is_some_and(|c| c.training))
    }

    /// The metric key of its condition, `tilt_10_15` ([`Condition::key`]).
    pub fn key(&self) -> String {
        match self.factor.as_str() {
            "training" => "training".to_string(),
            f => format!("{f}_{}", self.level.replace('-', "_")),
        }
    }
}

/// The rows of `evaluations`, in [`CONDITIONS`] order, methods in [`Method::ALL`] order.
pub fn rows(evaluations: &[Evaluation]) -> Vec<RobustnessRow> {
    let mut out = Vec::new();
    for (c, condition) in CONDITIONS.iter().enumerate() {
        for (m, method) in Method::ALL.into_iter().enumerate() {
            let group: Vec<&Evaluation> =
                evaluations.iter().filter(|e| e.condition == c && e.method == method).collect();
            if group.is_empty() {
                continue;
            }
            let per_seed = |f: fn(&crate::experiment::record::EpisodeRecord) -> f64| {
                group
                    .iter()
                    .map(|e| mean(&e.episodes.iter().map(f).collect::<Vec<_>>()))
                    .collect::<Vec<f64>>()
            };
            let success = per_seed(|e| f64::from(u8::from(e.success)));
            let reward = per_seed(|e| e.reward);
            let steps = per_seed(|e| e.steps as f64);
            let (success_sample, reward_sample, over) = if group.len() > 1 {
                (success.clone(), reward.clone(), "seeds")
            } else {
                let e = &group[0].episodes;
                (
                    e.iter().map(|e| f64::from(u8::from(e.success))).collect(),
                    e.iter().map(|e| e.reward).collect(),
                    "episodes",
                )
            };
            let purpose = ROBUSTNESS_STREAM + 8 * c as u64 + 2 * m as u64;
            let ci = |sample: &[f64], purpose: u64| {
                let mut rng = bootstrap_rng(purpose);
                bootstrap_ci(sample, mean, TABLE_RESAMPLES, TABLE_CONFIDENCE, &mut rng)
                    .unwrap_or((f64::NAN, f64::NAN))
            };
            let (s_lo, s_hi) = ci(&success_sample, purpose);
            let (r_lo, r_hi) = ci(&reward_sample, purpose + 1);
            out.push(RobustnessRow {
                method: method.name().to_string(),
                factor: condition.factor.name().to_string(),
                level: condition.level.to_string(),
                seeds: group.len(),
                episodes: group.iter().map(|e| e.episodes.len()).sum(),
                success_rate: mean(&success),
                mean_steps: mean(&steps),
                mean_reward: mean(&reward),
                success_ci_lo: s_lo,
                success_ci_hi: s_hi,
                reward_ci_lo: r_lo,
                reward_ci_hi: r_hi,
                ci_over: over.to_string(),
                training: Some(group.iter().all(|e| e.training)),
            });
        }
    }
    out
}

/// The CSV text of `rows`.
pub fn to_csv(rows: &[RobustnessRow], path: &Path) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| Error::format(path, e.to_string()))?;
    }
    w.into_inner().map_err(|e| Error::format(path, e.to_string()))
}

/// Read `robustness.csv`, checking the header and that every row names a known method and
/// condition.
pub fn read_csv(path: &Path) -> Result<Vec<RobustnessRow>> {
    let mut reader =
        csv::Reader::from_path(path).map_err(|e| Error::format(path, e.to_string()))?;
    let header = reader.headers().map_err(|e| Error::format(path, e.to_string()))?.clone();
    if header.iter().ne(ROBUSTNESS_CSV_HEADER) {
        return Err(Error::format(
            path,
            format!("header must be {}", ROBUSTNESS_CSV_HEADER.join(",")),
        ));
    }
    let mut rows = Vec::new();
    for (i, row) in reader.deserialize::<RobustnessRow>().enumerate() {
        let row = row.map_err(|e| Error::format(path, format!("row {}: {e}", i + 1)))?;
        let known_method = Method::ALL.iter().any(|m| m.name() == row.method);
        if !known_method || Condition::of_key(&row.key()).is_none() {
            return Err(Error::format(
                path,
                format!("row {}: unknown method or condition {} {}", i + 1, row.method, row.key()),
            ));
        }
        rows.push(row);
    }
    Ok(rows)
}

/// The table of the reproduction folder `dir`, if `pegrl robustness` wrote one, once its
/// manifest (`DIR/robustness/DONE`, [`write()`]) holds: a table without one, or whose files
/// differ from it, is refused, naming what differs.
pub fn read(dir: &Path) -> Result<Option<Vec<RobustnessRow>>> {
    let path = csv_path(dir);
    if !path.is_file() {
        return Ok(None);
    }
    let folder = dir.join(ROBUSTNESS_DIR);
    let listed = manifest::manifest(&folder)
        .is_some_and(|m| m.files.iter().any(|f| f.path == ROBUSTNESS_CSV));
    let why = match manifest::damage(&folder) {
        None if listed => None,
        None => Some(format!("its manifest does not list {ROBUSTNESS_CSV}")),
        Some(why) => Some(why),
    };
    if let Some(why) = why {
        return Err(Error::Other(format!(
            "the robustness table {} cannot be trusted: {why}; run `pegrl robustness {}` \
             to make it again",
            path.display(),
            dir.display()
        )));
    }
    read_csv(&path).map(Some)
}

/// Episodes per evaluation of the table's fewest: the row with the fewest episodes per
/// seed (`None` for an empty table).
pub fn episodes_per_evaluation(rows: &[RobustnessRow]) -> Option<usize> {
    rows.iter().map(|r| r.episodes / r.seeds.max(1)).min()
}

/// `DIR/robustness/robustness.csv`.
pub fn csv_path(dir: &Path) -> PathBuf {
    dir.join(ROBUSTNESS_DIR).join(ROBUSTNESS_CSV)
}

/// `DIR/robustness/robustness.md`.
pub fn md_path(dir: &Path) -> PathBuf {
    dir.join(ROBUSTNESS_DIR).join(ROBUSTNESS_MD)
}

/// The row of `method` at the condition `key`.
pub fn find<'a>(rows: &'a [RobustnessRow], method: &str, key: &str) -> Option<&'a RobustnessRow> {
    rows.iter().find(|r| r.method == method && r.key() == key)
}

/// A method's drop on a factor: (success at training − lowest success over the factor's
/// levels outside the training distribution, the level of that lowest success).
pub fn drop_on(rows: &[RobustnessRow], method: &str, factor: Factor) -> Option<(f64, String)> {
    let training = find(rows, method, "training")?.success_rate;
    let shifted = |r: &&RobustnessRow| r.factor == factor.name() && !r.is_training();
    let worst = rows
        .iter()
        .filter(|r| r.method == method)
        .filter(shifted)
        .min_by(|a, b| a.success_rate.total_cmp(&b.success_rate))?;
    Some((training - worst.success_rate, worst.level.clone()))
}

/// One claim of the paper with its measured verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    /// The method the claim is about.
    pub method: Method,
    /// The claim, quoted, with its section.
    pub claim: &'static str,
    /// `holds`, `does not hold`, or why it cannot be judged.
    pub verdict: String,
    /// The numbers behind the verdict.
    pub measured: String,
}

/// A change of a rate in percentage points, signed: `-31`, `+6`, `0`.
fn signed(x: f64) -> String {
    let v = (100.0 * x).round();
    if v == 0.0 { "0".to_string() } else { format!("{v:+}") }
}

/// The paper's robustness claims judged by [`VERDICT_RULE`] on `rows`.
pub fn claims(rows: &[RobustnessRow]) -> Vec<Claim> {
    let specs = [
        (
            Method::Fuzzy,
            "§3.3: the fuzzy controller's \"assembly effect … decreased when we slightly \
             changed the initial position and angle of the peg\"",
        ),
        (
            Method::Sarsa,
            "§3.4: SARSA has \"robustness against changes in the initial position and angle\"",
        ),
        (
            Method::Ddpg,
            "§3.5: DDPG has \"robustness against changes in the initial position and angle\"",
        ),
    ];
    let pct = |x: f64| format!("{:.0}", 100.0 * x);
    specs
        .into_iter()
        .map(|(method, claim)| {
            let mut measured = Vec::new();
            let mut excess = Vec::new();
            let mut judged = true;
            for factor in [Factor::Tilt, Factor::Offset] {
                let own = drop_on(rows, method.name(), factor);
                let constant = drop_on(rows, "constant", factor);
                match (own, constant) {
                    (Some((d, at)), Some((dc, atc))) => {
                        let share = |drop: f64, m: &str| {
                            let t = find(rows, m, "training").map_or(0.0, |r| r.success_rate);
                            if t > 0.0 { drop / t } else { f64::NAN }
                        };
                        let (l, lc) = (share(d, method.name()), share(dc, "constant"));
                        measured.push(format!(
                            "{}: {} points at {at}, loss {l:.2}; best constant {} points at \
                             {atc}, loss {lc:.2}",
                            factor.name(),
                            signed(-d),
                            signed(-dc)
                        ));
                        if l.is_nan() || lc.is_nan() {
                            judged = false;
                        }
                        excess.push((l, l - lc));
                    }
                    _ => judged = false,
                }
            }
            let small = [method.name(), "constant"].into_iter().find_map(|m| {
                let r = find(rows, m, "training")?;
                let per = r.episodes / r.seeds.max(1);
                let learner = matches!(m, "sarsa" | "ddpg");
                let too_few =
                    per < MIN_VERDICT_EPISODES || (learner && r.seeds < MIN_VERDICT_SEEDS);
                too_few.then(|| format!("{m} {} × {per}", r.seeds))
            });
            let verdict = if let Some(small) = small {
                format!(
                    "cannot be judged ({small} evaluations × episodes; the rule needs at least \
                     {MIN_VERDICT_SEEDS} learner seeds and {MIN_VERDICT_EPISODES} episodes per \
                     evaluation)"
                )
            } else if !judged {
                "cannot be judged (the method or the sweep's best constant is missing, or has \
                 no training success)"
                    .to_string()
            } else {
                let holds = match method {
                    Method::Fuzzy => excess.iter().any(|&(d, x)| d > MARGIN && x > MARGIN),
                    _ => excess.iter().all(|&(_, x)| x <= MARGIN),
                };
                if holds { "holds" } else { "does not hold" }.to_string()
            };
            let training = find(rows, method.name(), "training")
                .map(|r| format!("training success {} %; ", pct(r.success_rate)))
                .unwrap_or_default();
            Claim { method, claim, verdict, measured: format!("{training}{}", measured.join("; ")) }
        })
        .collect()
}

/// A method's column header.
fn method_label(method: &str, constant: Option<[f64; 3]>) -> String {
    match (method, constant) {
        ("constant", Some([a, b, c])) => format!("best constant ({a}, {b}, {c})"),
        ("constant", None) => "best constant".to_string(),
        (m, _) => m.to_string(),
    }
}

/// The Markdown of the table and the claims.
pub fn markdown(rows: &[RobustnessRow], constant: Option<[f64; 3]>, missing: &[String]) -> String {
    let methods: Vec<&str> = Method::ALL
        .iter()
        .map(|m| m.name())
        .filter(|m| rows.iter().any(|r| r.method == *m))
        .collect();
    let mut out = String::from("# Robustness: every method under shifted starts and physics\n\n");
    out.push_str(
        "Success rate [95 % bootstrap interval] and mean cumulative reward of each method's \
         greedy evaluation, on the same held-out start poses for every method at a level. One \
         factor is shifted at a time; (T) marks a level inside the training distribution.\n\n",
    );
    let _ = write!(out, "| Factor | Level |");
    for m in &methods {
        let _ = write!(out, " {} |", method_label(m, constant));
    }
    out.push_str("\n|---|---|");
    out.push_str(&"---|".repeat(methods.len()));
    out.push('\n');
    for condition in &CONDITIONS {
        let key = condition.key();
        let training = {
            let mut at = rows.iter().filter(|r| r.key() == key);
            match at.next() {
                Some(first) => first.is_training() && at.all(RobustnessRow::is_training),
                None => condition.training,
            }
        };
        let mark = if training && condition.factor != Factor::Training { " (T)" } else { "" };
        let _ = write!(out, "| {} | {}{mark} |", condition.factor.describe(), condition.level);
        for m in &methods {
            match find(rows, m, &key) {
                Some(r) => {
                    let _ = write!(
                        out,
                        " {:.0} % [{:.0}–{:.0}], {:.2} |",
                        100.0 * r.success_rate,
                        100.0 * r.success_ci_lo,
                        100.0 * r.success_ci_hi,
                        r.mean_reward
                    );
                }
                None => out.push_str(" – |"),
            }
        }
        out.push('\n');
    }
    let seeds: Vec<String> = methods
        .iter()
        .filter_map(|m| {
            find(rows, m, "training")
                .map(|r| format!("{m} {} × {}", r.seeds, r.episodes / r.seeds.max(1)))
        })
        .collect();
    // What each interval resamples, as `rows` chose it: one evaluation has only episodes.
    let over = |what: &str| -> Vec<&str> {
        methods
            .iter()
            .copied()
            .filter(|m| find(rows, m, "training").is_some_and(|r| r.ci_over == what))
            .collect()
    };
    let mut intervals = Vec::new();
    for (what, text) in
        [("seeds", "over the seeds"), ("episodes", "over the episodes of one evaluation")]
    {
        let ms = over(what);
        if !ms.is_empty() {
            intervals.push(format!("{text} for {}", ms.join(", ")));
        }
    }
    let _ = writeln!(
        out,
        "\nEvaluations × episodes: {}. Intervals: {}.",
        seeds.join(", "),
        intervals.join("; ")
    );
    for m in missing {
        let _ = writeln!(out, "\nLeft out: {m}.");
    }
    out.push_str("\n## The paper's claims\n\n");
    let _ = writeln!(out, "Rule: {VERDICT_RULE}\n");
    out.push_str("| Method | Claim | Verdict | Measured |\n|---|---|---|---|\n");
    for c in claims(rows) {
        let _ = writeln!(
            out,
            "| {} | {} | **{}** | {} |",
            c.method.name(),
            c.claim,
            c.verdict,
            c.measured
        );
    }
    out
}

/// What [`write()`] wrote.
#[derive(Debug, Clone)]
pub struct RobustnessFiles {
    /// `robustness.csv`.
    pub csv: PathBuf,
    /// `robustness.md`.
    pub md: PathBuf,
    /// The figure's stem.
    pub figure: PathBuf,
    /// The rows.
    pub rows: Vec<RobustnessRow>,
}

/// Write `robustness.csv`, `robustness.md` and the figure into `dir/robustness/`.
pub fn write(dir: &Path, run: &RobustnessRun) -> Result<RobustnessFiles> {
    let out = dir.join(ROBUSTNESS_DIR);
    // Gone before any file changes, so an interrupted write never leaves a manifest that
    // vouches for an older table.
    let done = out.join(files::DONE);
    if done.exists() {
        std::fs::remove_file(&done).map_err(|e| Error::io(&done, e))?;
    }
    let rows = rows(&run.evaluations);
    let csv = out.join(ROBUSTNESS_CSV);
    write_atomic(&csv, &to_csv(&rows, &csv)?)?;
    let md = out.join(ROBUSTNESS_MD);
    write_atomic(&md, markdown(&rows, run.constant, &run.missing).as_bytes())?;
    let figure = out.join(ROBUSTNESS_FIGURE);
    write_figure(&rows, run.constant, &figure)?;
    write_manifest(&out, &figure)?;
    Ok(RobustnessFiles { csv, md, figure, rows })
}

/// Write `DONE` in `out` (`DIR/robustness/`): the manifest of the table, its Markdown and
/// its figure ([`manifest::Manifest`]; the evaluation folders below have their own), so
/// that `check` reads only a table pegrl wrote.
fn write_manifest(out: &Path, figure: &Path) -> Result<()> {
    let (png, svg) = figure_paths(figure);
    let mut entries = Vec::new();
    for path in [out.join(ROBUSTNESS_CSV), out.join(ROBUSTNESS_MD), png, svg] {
        let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        entries.push(FileEntry {
            path: name,
            bytes: bytes.len() as u64,
            sha256: manifest::sha256_hex(&bytes),
        });
    }
    entries.sort_by(|a, b| a.path.cmp(&b.path));
    let m = Manifest {
        format: manifest::FORMAT.to_string(),
        version: manifest::VERSION,
        kind: FolderKind::Evaluation,
        pegrl: env!("CARGO_PKG_VERSION").to_string(),
        policy_sha256: None,
        depends: Depends::current(),
        files: entries,
    };
    let done = out.join(files::DONE);
    let text = toml::to_string(&m).map_err(|e| Error::format(&done, e.to_string()))?;
    let header = "# pegrl manifest: the robustness table and its figure are finished, and \
                  these are their files (docs/run-folders.md).\n";
    write_atomic(&done, format!("{header}{text}").as_bytes())
}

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
    let mut x = 20;
    for (m, method) in Method::ALL.into_iter().enumerate() {
        if !rows.iter().any(|r| r.method == method.name()) {
            continue;
        }
        let label = method_label(method.name(), constant);
        legend_area.draw(&PathElement::new([(x, 20), (x + 30, 20)], COLOURS[m].stroke_width(3)))?;
        legend_area.draw(&Circle::new((x + 15, 20), 4, COLOURS[m].filled()))?;
        legend_area.draw_text(
            &label,
            &font(18).pos(Pos::new(HPos::Left, VPos::Center)),
            (x + 38, 20),
        )?;
        x += 60 + 11 * label.chars().count() as i32;
    }
    let panels = charts.split_evenly((2, Factor::SHIFTED.len()));
    for (p, area) in panels.iter().enumerate() {
        let factor = Factor::SHIFTED[p % Factor::SHIFTED.len()];
        let success = p < Factor::SHIFTED.len();
        let levels: Vec<&Condition> = CONDITIONS.iter().filter(|c| c.factor == factor).collect();
        let value =
            |r: &RobustnessRow| if success { 100.0 * r.success_rate } else { r.mean_reward };
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for r in rows.iter().filter(|r| r.factor == factor.name()) {
            let (a, b) = if success {
                (100.0 * r.success_ci_lo, 100.0 * r.success_ci_hi)
            } else {
                (r.reward_ci_lo, r.reward_ci_hi)
            };
            for v in [value(r), a, b] {
                if v.is_finite() {
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
        }
        let (lo, hi) = if success {
            (0.0, 105.0)
        } else if lo.is_finite() && hi > lo {
            let pad = 0.08 * (hi - lo);
            (lo - pad, hi + pad)
        } else if lo.is_finite() {
            (lo - 1.0, hi + 1.0)
        } else {
            (0.0, 1.0)
        };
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
                    let r = find(rows, method.name(), &c.key())?;
                    let (a, b) = if success {
                        (100.0 * r.success_ci_lo, 100.0 * r.success_ci_hi)
                    } else {
                        (r.reward_ci_lo, r.reward_ci_hi)
                    };
                    // Methods side by side at a level, so equal values stay visible.
                    let x = i as f64 + 0.06 * (m as f64 - 1.5);
                    Some((x, value(r), a, b))
                })
                .collect();
            let colour = COLOURS[m];
            chart.draw_series(LineSeries::new(
                points.iter().map(|p| (p.0, p.1)),
                colour.stroke_width(2),
            ))?;
            chart
                .draw_series(points.iter().map(|p| Circle::new((p.0, p.1), 4, colour.filled())))?;
            chart.draw_series(points.iter().filter(|p| p.2.is_finite() && p.3.is_finite()).map(
                |p| PathElement::new([(p.0, p.2), (p.0, p.3)], colour.mix(0.6).stroke_width(1)),
            ))?;
        }
    }
    Ok(())
}

/// Draw the figure to `<stem>.svg` and `<stem>.png`, each atomically, the PNG renamed into
/// place only after the SVG (as every figure of [`crate::report::plot`]).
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

#[cfg(test)]
mod tests {
    use super::*;

    fn row(method: &str, factor: &str, level: &str, success: f64) -> RobustnessRow {
        RobustnessRow {
            method: method.into(),
            factor: factor.into(),
            level: level.into(),
            seeds: 1,
            episodes: 100,
            success_rate: success,
            mean_steps: 10.0,
            mean_reward: -2.0,
            success_ci_lo: success,
            success_ci_hi: success,
            reward_ci_lo: -2.0,
            reward_ci_hi: -2.0,
            ci_over: "episodes".into(),
            training: None,
        }
    }

    fn table(method: &str, training: f64, tilt: [f64; 3], offset: [f64; 3]) -> Vec<RobustnessRow> {
        let mut rows = vec![row(method, "training", "default", training)];
        if matches!(method, "sarsa" | "ddpg") {
            rows[0].seeds = MIN_VERDICT_SEEDS;
            rows[0].episodes = MIN_VERDICT_SEEDS * 100;
        }
        for (l, s) in ["0-5", "5-10", "10-15"].iter().zip(tilt) {
            rows.push(row(method, "tilt", l, s));
        }
        for (l, s) in ["0-0.75", "0.75-1.5", "1.5-2"].iter().zip(offset) {
            rows.push(row(method, "offset", l, s));
        }
        rows
    }

    /// The rule judges a loss beside the constant's, as a share of the training success: a
    /// loss the constant shares is no verdict against the learner, one beyond it by more
    /// than the margin is, even when the points lost are the constant's.
    #[test]
    fn verdicts_follow_the_rule() {
        let mut rows = table("constant", 1.0, [1.0, 1.0, 0.8], [1.0, 1.0, 0.9]);
        // Loss 0.2 on tilt, as the constant's.
        rows.extend(table("sarsa", 0.5, [0.5, 0.5, 0.4], [0.5, 0.5, 0.5]));
        // The constant's 20 points, but 0.4 of its training success.
        rows.extend(table("ddpg", 0.5, [0.5, 0.5, 0.3], [0.5, 0.5, 0.5]));
        // Loss 0.4, beyond the constant's by 0.2; the in-distribution offsets do not count.
        rows.extend(table("fuzzy", 1.0, [1.0, 1.0, 0.6], [0.1, 0.1, 1.0]));
        let verdicts: Vec<(Method, String)> =
            claims(&rows).into_iter().map(|c| (c.method, c.verdict)).collect();
        assert_eq!(
            verdicts,
            vec![
                (Method::Fuzzy, "holds".to_string()),
                (Method::Sarsa, "holds".to_string()),
                (Method::Ddpg, "does not hold".to_string()),
            ]
        );
        let mut never = table("constant", 1.0, [1.0, 1.0, 0.8], [1.0, 1.0, 0.9]);
        never.extend(table("sarsa", 0.0, [0.0; 3], [0.0; 3]));
        assert!(claims(&never)[1].verdict.starts_with("cannot"), "{:?}", claims(&never)[1]);
        // Too few seeds, or too few episodes, and nothing is judged.
        let mut few = rows.clone();
        few.iter_mut().filter(|r| r.method == "sarsa").for_each(|r| r.seeds = 2);
        assert!(claims(&few)[1].verdict.contains("sarsa 2 × 150"), "{:?}", claims(&few)[1]);
        let mut short = rows.clone();
        short.iter_mut().filter(|r| r.method == "constant").for_each(|r| r.episodes = 49);
        assert!(claims(&short).iter().all(|c| c.verdict.contains("constant 1 × 49")));
        let without_constant: Vec<_> =
            rows.into_iter().filter(|r| r.method != "constant").collect();
        assert!(claims(&without_constant).iter().all(|c| c.verdict.starts_with("cannot")));
    }

    /// The training marks the evaluations give (an overlay's) decide the worst level outside
    /// training and the (T) marks, not the defaults'.
    #[test]
    fn training_marks_come_from_the_rows() {
        let mut rows = table("constant", 1.0, [1.0, 1.0, 0.8], [1.0, 1.0, 0.9]);
        assert_eq!(drop_on(&rows, "constant", Factor::Offset).unwrap().1, "1.5-2");
        // As if the runs had trained on offsets 0–0.5 mm only.
        for r in rows.iter_mut().filter(|r| r.factor == "offset") {
            r.training = Some(false);
        }
        rows[4].success_rate = 0.5;
        assert_eq!(drop_on(&rows, "constant", Factor::Offset).unwrap().1, "0-0.75");
        let md = markdown(&rows, None, &[]);
        assert!(md.contains("| 0-0.75 |") && md.contains("| 5-10 (T) |"), "{md}");
    }

    #[test]
    fn csv_round_trips_and_unknown_conditions_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(ROBUSTNESS_CSV);
        let rows = table("ddpg", 1.0, [1.0, 0.9, 0.5], [1.0, 1.0, 0.2]);
        std::fs::write(&path, to_csv(&rows, &path).unwrap()).unwrap();
        assert_eq!(read_csv(&path).unwrap(), rows);
        let bad = vec![row("ddpg", "tilt", "20-30", 1.0)];
        std::fs::write(&path, to_csv(&bad, &path).unwrap()).unwrap();
        let e = read_csv(&path).unwrap_err().to_string();
        assert!(e.contains("tilt_20_30") && e.contains(ROBUSTNESS_CSV), "{e}");
    }
}
