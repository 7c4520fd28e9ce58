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

pub mod claims;
pub mod figure;

pub use claims::{
    Claim, MARGIN, MIN_VERDICT_EPISODES, MIN_VERDICT_SEEDS, VERDICT_RULE, claims, drop_on, markdown,
};
pub use figure::write_figure;

use crate::error::{Error, Result};
use crate::experiment::robustness::{CONDITIONS, Condition, Evaluation, Method, RobustnessRun};
use crate::io::write_atomic;
use crate::report::stats::{TABLE_CONFIDENCE, TABLE_RESAMPLES, bootstrap_ci, bootstrap_rng, mean};
use crate::store::layout::{
    DONE, FolderKind, ROBUSTNESS_CSV, ROBUSTNESS_DIR, ROBUSTNESS_FIGURE, ROBUSTNESS_MD,
};
use crate::store::manifest::{self, Trust};
use crate::store::record::{EpisodeRecord, Table};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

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
            let per_seed = |f: fn(&EpisodeRecord) -> f64| {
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

/// `robustness.csv` ([`Table::read`]): every row names a known method and condition, once,
/// with the values [`rows`] can write.
impl Table for RobustnessRow {
    const HEADER: &'static [&'static str] = &ROBUSTNESS_CSV_HEADER;
    const ROW: &'static str = "method and level";

    fn check(rows: &[Self], path: &Path) -> Result<()> {
        for (i, row) in rows.iter().enumerate() {
            let known_method = Method::ALL.iter().any(|m| m.name() == row.method);
            if !known_method || Condition::of_key(&row.key()).is_none() {
                return Err(Error::format(
                    path,
                    format!(
                        "row {}: unknown method or condition {} {}",
                        i + 1,
                        row.method,
                        row.key()
                    ),
                ));
            }
            check_row(path, i + 1, row)?;
            if rows[..i].iter().any(|r| r.method == row.method && r.key() == row.key()) {
                return Err(Error::format(
                    path,
                    format!("row {}: {} {} appears twice", i + 1, row.method, row.key()),
                ));
            }
        }
        Ok(())
    }
}

/// The value checks of row `n` (from 1) of a robustness table: what [`rows`] can write.
fn check_row(path: &Path, n: usize, row: &RobustnessRow) -> Result<()> {
    let values = [
        ("success_rate", row.success_rate),
        ("mean_steps", row.mean_steps),
        ("mean_reward", row.mean_reward),
        ("success_ci_lo", row.success_ci_lo),
        ("success_ci_hi", row.success_ci_hi),
        ("reward_ci_lo", row.reward_ci_lo),
        ("reward_ci_hi", row.reward_ci_hi),
    ];
    crate::store::record::require_finite(path, n, &values)?;
    let refused = |message: String| Err(Error::format(path, format!("row {n}: {message}")));
    if row.seeds == 0 || row.episodes < row.seeds {
        return refused(format!(
            "{} seeds and {} episodes: at least one seed, and one episode per seed",
            row.seeds, row.episodes
        ));
    }
    let over = if row.seeds > 1 { "seeds" } else { "episodes" };
    if row.ci_over != over {
        return refused(format!(
            "field `ci_over` is `{}`, expected `{over}` for {} seeds (intervals over the \
             seeds when there are several, over the episodes of one evaluation otherwise)",
            row.ci_over, row.seeds
        ));
    }
    let unit = |v: f64| (0.0..=1.0).contains(&v);
    if !(unit(row.success_rate) && unit(row.success_ci_lo) && unit(row.success_ci_hi))
        || row.success_ci_lo > row.success_ci_hi
        || row.reward_ci_lo > row.reward_ci_hi
        || row.mean_steps < 1.0
    {
        return refused(
            "success_rate and its interval must be in [0, 1], each interval's low end at most \
             its high end, mean_steps ≥ 1"
                .into(),
        );
    }
    Ok(())
}

/// The table of the reproduction folder `dir`, if one was written, once its manifest
/// (`DIR/robustness/DONE`, [`write()`]) holds: a table without one, or whose files differ
/// from it, is refused, naming what differs.
pub fn read(dir: &Path) -> Result<Option<Vec<RobustnessRow>>> {
    let path = csv_path(dir);
    if !path.is_file() {
        return Ok(None);
    }
    let folder = dir.join(ROBUSTNESS_DIR);
    let why = match manifest::trust(&folder) {
        Trust::Intact(m) if m.files.iter().any(|f| f.path == ROBUSTNESS_CSV) => None,
        Trust::Intact(_) => Some(format!("its manifest does not list {ROBUSTNESS_CSV}")),
        Trust::Unfinished => Some("unfinished (no DONE)".to_string()),
        Trust::Damaged(why) => Some(why),
    };
    if let Some(why) = why {
        return Err(Error::refused(
            format!(
                "the robustness table {} cannot be trusted: {why}; `pegrl robustness {}` makes \
                 it again",
                path.display(),
                dir.display()
            ),
            None,
        ));
    }
    RobustnessRow::read(&path).map(Some)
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

/// Write `robustness.csv`, `robustness.md` and the figure into `dir/robustness/`, then its
/// `DONE`: the manifest of these files (the evaluation folders below have their own), so
/// that `check` reads only a table pegrl wrote.
pub fn write(dir: &Path, run: &RobustnessRun) -> Result<RobustnessFiles> {
    let out = dir.join(ROBUSTNESS_DIR);
    // Gone before any file changes, so an interrupted write never leaves a manifest that
    // vouches for an older table.
    let done = out.join(DONE);
    if done.exists() {
        std::fs::remove_file(&done).map_err(|e| Error::io(&done, e))?;
    }
    let rows = rows(&run.evaluations);
    let csv = out.join(ROBUSTNESS_CSV);
    RobustnessRow::write(&rows, &csv)?;
    let md = out.join(ROBUSTNESS_MD);
    write_atomic(&md, markdown(&rows, run.constant, &run.missing).as_bytes())?;
    let figure = out.join(ROBUSTNESS_FIGURE);
    write_figure(&rows, run.constant, &figure)?;
    manifest::write(&out, FolderKind::Robustness, None)?;
    Ok(RobustnessFiles { csv, md, figure, rows })
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::robustness::Factor;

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
            rows[0].ci_over = "seeds".into();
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
        std::fs::write(&path, RobustnessRow::csv(&rows, &path).unwrap()).unwrap();
        assert_eq!(RobustnessRow::read(&path).unwrap(), rows);
        let bad = vec![row("ddpg", "tilt", "20-30", 1.0)];
        std::fs::write(&path, RobustnessRow::csv(&bad, &path).unwrap()).unwrap();
        let e = RobustnessRow::read(&path).unwrap_err().to_string();
        assert!(e.contains("tilt_20_30") && e.contains(ROBUSTNESS_CSV), "{e}");
    }

    #[test]
    fn the_reader_refuses_values_no_table_holds() {
        let path = Path::new("robustness.csv");
        let rows = table("fuzzy", 0.9, [0.9, 0.8, 0.5], [0.9, 0.9, 0.7]);
        let good = RobustnessRow::csv(&rows, path).unwrap();
        assert_eq!(RobustnessRow::parse(&good, path).unwrap(), rows);
        let text = String::from_utf8(good).unwrap();
        let first = text.lines().nth(1).unwrap().to_string();
        for (bad, needle) in [
            (first.replace(",0.9,10.0,", ",NaN,10.0,"), "row 1: field `success_rate` is NaN"),
            (first.replace(",0.9,10.0,", ",1.5,10.0,"), "row 1: success_rate and its interval"),
            (first.replace(",1,100,", ",0,100,"), "row 1: 0 seeds and 100 episodes"),
            (first.replace(",episodes", ",seeds"), "row 1: field `ci_over` is `seeds`"),
        ] {
            assert_ne!(bad, first, "{needle}: the edit did not apply");
            let edited = text.replacen(&first, &bad, 1);
            let e = RobustnessRow::parse(edited.as_bytes(), path).unwrap_err().to_string();
            assert!(e.starts_with("robustness.csv: ") && e.contains(needle), "{e}");
        }
        let twice = format!("{text}{first}\n");
        let e = RobustnessRow::parse(twice.as_bytes(), path).unwrap_err().to_string();
        assert!(e.contains("row 8: fuzzy training appears twice"), "{e}");
    }
}
