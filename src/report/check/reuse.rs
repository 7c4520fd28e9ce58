//! Which folder a check reads: the folder it is given as it is, the default reproduction
//! folder when that is exactly the reproduction the check would run, or a reproduction it
//! runs first.

use crate::config::overlay;
use crate::config::{EVAL_EPISODES, ExperimentConfig};
use crate::error::Result;
use crate::experiment::reproduce::state::inspect;
use crate::experiment::reproduce::{ReproduceOptions, Reproduction};
use crate::experiment::robustness::{self, CONDITIONS};
use crate::experiment::sweep;
use crate::report::check::Expectations;
use crate::store::layout::{CHECK_DIR, CONFIG, REPRODUCE_DIR, ROBUSTNESS_DIR, SWEEP_DIR};
use crate::store::manifest::{Trust, trust};
use std::path::{Path, PathBuf};

/// What `pegrl check` is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckOptions {
    /// The expectations file.
    pub expect: PathBuf,
    /// The reproduction folder: filled with what is missing, then checked (default: the
    /// default reproduction folder when it is reusable, else `runs/check`).
    pub dir: Option<PathBuf>,
    /// Seeds (default: the expectations file's).
    pub seeds: Option<usize>,
    /// Check the folder as it is, running nothing.
    pub reuse: bool,
    /// An experiment file laid over every experiment's defaults.
    pub overlay: Option<PathBuf>,
}

/// What the default reproduction folder is to a check.
#[derive(Debug, Clone, PartialEq)]
pub enum Reuse {
    /// Exactly the reproduction the check would run: it is read, and nothing runs.
    Reused,
    /// Not that reproduction, and why.
    NotReused(String),
}

/// How a check goes about it ([`CheckOptions::plan`]).
#[derive(Debug, Clone)]
pub struct CheckPlan {
    /// The expectations.
    pub expectations: Expectations,
    /// The folder the check reads.
    pub dir: PathBuf,
    /// The seeds it asks of every experiment.
    pub seeds: usize,
    /// The reproduction to run into it first, if any.
    pub reproduce: Option<ReproduceOptions>,
    /// Whether that reproduction makes the robustness table (a bound reads it).
    pub robustness: bool,
    /// What became of the default reproduction folder, when the check considered it.
    pub reuse: Option<Reuse>,
}

impl CheckOptions {
    /// Read the expectations and decide the folder: with `reuse`, the folder given (else
    /// `runs/check`) as it is; without a folder given, the default reproduction folder when
    /// it is exactly the reproduction the check would run ([`unfinished_reproduction`]);
    /// else a reproduction into the folder first.
    pub fn plan(&self) -> Result<CheckPlan> {
        overlay::require_no_experiment(
            self.overlay.as_deref(),
            "a check lays the file over every experiment",
        )?;
        let expectations = Expectations::load(&self.expect)?;
        let robustness = expectations.needs_robustness();
        let mut opts =
            ReproduceOptions::new(self.dir.clone().unwrap_or_else(|| PathBuf::from(CHECK_DIR)));
        opts.seeds = self.seeds.unwrap_or(expectations.seeds);
        opts.overlay = self.overlay.clone();
        opts.validate()?;
        let mut plan = CheckPlan {
            expectations,
            dir: opts.out.clone(),
            seeds: opts.seeds,
            reproduce: None,
            robustness,
            reuse: None,
        };
        if self.reuse {
            return Ok(plan);
        }
        if self.dir.is_none() && Path::new(REPRODUCE_DIR).is_dir() {
            let candidate = ReproduceOptions { out: REPRODUCE_DIR.into(), ..opts.clone() };
            match unfinished_reproduction(&candidate, robustness)? {
                None => {
                    plan.dir = candidate.out;
                    plan.reuse = Some(Reuse::Reused);
                    return Ok(plan);
                }
                Some(why) => plan.reuse = Some(Reuse::NotReused(why)),
            }
        }
        plan.reproduce = Some(opts);
        Ok(plan)
    }
}

/// Why `opts.out` is not a finished reproduction of exactly `opts` (unsharded, the default
/// sweep grid), `None` when it is. "Exactly" means: the checker of a reproduction's state
/// finds no problem against the record `opts` would write — every job finished under the
/// configuration it would run (the same experiments, seeds, episodes, overlay and
/// defaults), every learning run with its default evaluation, no other finished run, the
/// sweep whole, one dependency set, this machine's — and the sweep is this machine's too.
/// Such a folder is what a reproduction of `opts` would leave after running nothing, so
/// checking it gives the lines a fresh reproduction would. With `needs_robustness` (a
/// bound reads the robustness table) the table must also be current.
pub fn unfinished_reproduction(
    opts: &ReproduceOptions,
    needs_robustness: bool,
) -> Result<Option<String>> {
    let out = &opts.out;
    if !out.is_dir() {
        return Ok(Some(format!("{} does not exist", out.display())));
    }
    let (sweep_cfg, grid) = opts.sweep()?;
    let expected = Reproduction::of(opts, &grid, &sweep_cfg)?;
    if let Some(problem) = inspect(out, Some(&expected))?.problems.first() {
        return Ok(Some(problem.to_string()));
    }
    let sweep_dir = out.join(SWEEP_DIR);
    if !grid.is_empty() && !sweep::sweep_finished(&sweep_dir, &sweep_cfg, &grid) {
        return Ok(Some(format!("{} is not the finished sweep", sweep_dir.display())));
    }
    // A reproduction of `opts` makes the robustness table too; when a bound reads it, one
    // that is missing, fails its manifest, is shorter than the default evaluation or stale
    // (its evaluations are not of these runs) would fail or mislead the robustness bounds.
    if needs_robustness && let Some(why) = robustness_not_current(out)? {
        return Ok(Some(why));
    }
    Ok(None)
}

/// Why the robustness table of the reproduction `out` is not the one a robustness pass
/// would make of its runs now, `None` when it is: the table is there, its manifest holds,
/// every evaluation ran the default evaluation's episodes, and every run's evaluation at
/// the training condition is finished under the run's policy and configuration.
fn robustness_not_current(out: &Path) -> Result<Option<String>> {
    let rows = match crate::report::robustness::read(out) {
        Ok(Some(rows)) => rows,
        Ok(None) => {
            return Ok(Some(format!(
                "{} has no robustness table (a reproduction made without it?)",
                out.display()
            )));
        }
        Err(e) => return Ok(Some(e.to_string())),
    };
    match crate::report::robustness::episodes_per_evaluation(&rows) {
        Some(n) if n >= EVAL_EPISODES => {}
        n => {
            return Ok(Some(format!(
                "its robustness table has {} episodes per evaluation, not the default \
                 {EVAL_EPISODES}",
                n.unwrap_or(0)
            )));
        }
    }
    let subjects = match robustness::subjects(out, EVAL_EPISODES) {
        Ok(s) => s,
        Err(e) => return Ok(Some(e.to_string())),
    };
    let training = &CONDITIONS[0];
    for s in &subjects.list {
        let dir = s.dir(&out.join(ROBUSTNESS_DIR), training);
        let cfg = ExperimentConfig::load(&dir.join(CONFIG)).ok();
        let current = match trust(&dir) {
            Trust::Intact(m) => {
                m.policy_sha256 == s.policy_sha256 && cfg.as_ref() == Some(&s.config)
            }
            _ => false,
        };
        if !current {
            return Ok(Some(format!(
                "its robustness table is stale: {} is not the evaluation of the run's policy \
                 and configuration now",
                dir.display()
            )));
        }
    }
    Ok(None)
}
