//! The runs of `pegrl reproduce`: every experiment for seeds 1 … N, in parallel, each
//! learning run's saved policy evaluated, and the constant-stiffness sweep. The aggregate
//! figures and Table 3 made from them are [`crate::report`]'s.
//!
//! Layout of the output folder `DIR` (docs/run-folders.md):
//! - `DIR/<experiment>/seed-<k>/`: one run folder per job ([`mod@crate::experiment::run`]),
//!   with its `eval/`;
//! - `DIR/sweep/`: every constant stiffness of the action grid A³ on the held-out start
//!   poses that every saved policy is evaluated on ([`crate::experiment::sweep`]): the
//!   honest baseline of Table 3 and of `check`'s `policy_reward_minus_best_constant`;
//! - `DIR/reproduction.toml`: the job list, written when the reproduction starts
//!   ([`Reproduction`]).
//!
//! Restartable: a job whose folder the checker finds finished, intact, of the job's
//! configuration and of this machine's dependency set is skipped ([`state`]); one without
//! `DONE` or whose files no longer match it is run again, and every file is written
//! atomically, so an interrupted reproduction never leaves a half-written file.
//!
//! Scale-out: the jobs are every (experiment, seed) pair in a fixed order; shard I/N runs
//! the jobs at positions p with p mod N = I − 1, and the sweep's constants at positions
//! p with p mod N = I − 1 into `DIR/sweep-shards/I-of-N/`. A sharded invocation makes no
//! figures and no table: merging the shards' folder does, once every job of
//! `reproduction.toml` is finished, and never trains.

pub mod plan;
pub mod state;

pub use plan::{
    Job, MAX_SEEDS, ReproduceOptions, Reproduction, all_jobs, config_hash, jobs, sweep_config,
};

use crate::config::ExperimentConfig;
use crate::error::{Error, Result};
use crate::experiment::reproduce::plan::refuse_other_depends;
use crate::experiment::reproduce::state::{EvalState, JobReport, JobState, inspect};
use crate::experiment::run::{run, write_default_evaluation, write_run_and_evaluation};
use crate::experiment::sweep;
use crate::store::claim;
use crate::store::layout::{CONFIG, DONE, EVAL_DIR, FolderKind, SWEEP_DIR, run_dir};
use crate::store::policy::{load_policy, policy_path};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// What a reproduction did.
#[derive(Debug, Clone)]
pub struct ReproduceSummary {
    /// Jobs of this invocation (its shard).
    pub jobs: usize,
    /// Jobs run now.
    pub ran: usize,
    /// Jobs skipped because their run folder was complete.
    pub skipped: usize,
    /// Of the skipped jobs, those whose saved policy was evaluated again because the run's
    /// `eval/` was missing, unfinished or not its default evaluation.
    pub evaluated: usize,
    /// Whether the constant-stiffness sweep ran now (not when sharded or already finished).
    pub swept: bool,
    /// Whether this was a shard (which makes no figures and no table).
    pub sharded: bool,
    /// Finished folders of this invocation's jobs whose files no longer matched their
    /// manifest, with what differed: run again (or evaluated again, for an `eval/`).
    pub damaged: Vec<(PathBuf, String)>,
}

/// What a job of this invocation still needs.
enum Work {
    /// The whole run (its evaluation included).
    Run,
    /// Only the evaluation of the finished run's saved policy, this file.
    Evaluate(PathBuf),
}

/// What the job of `report`, configured by `cfg`, still needs, by its state: nothing for a
/// finished job of this configuration and machine with its default evaluation. A finished
/// run of another configuration, or one written under other [`Depends`], is an error:
/// skipping it would mix configurations or numbers, rerunning it would destroy a result.
fn work_of(
    report: &JobReport,
    cfg: &ExperimentConfig,
    damaged: &mut Vec<(PathBuf, String)>,
) -> Result<Option<Work>> {
    let dir = &report.dir;
    let run = match &report.state {
        JobState::Missing | JobState::Unfinished => return Ok(Some(Work::Run)),
        JobState::Damaged(why) => {
            damaged.push((dir.clone(), why.clone()));
            return Ok(Some(Work::Run));
        }
        JobState::Finished(run) => run,
    };
    refuse_other_depends(dir, &run.manifest.depends)?;
    if run.config.as_ref() != Some(cfg) {
        let what = match &run.config {
            Some(found) => format!(
                "its config.toml against this reproduction's: {}",
                found.differences(cfg, 5).join("; ")
            ),
            None => format!("its {CONFIG} cannot be read as a configuration"),
        };
        return Err(Error::refused(
            format!(
                "{} holds a finished run of another configuration than this reproduction's \
                 ({what}), which it neither reuses nor replaces",
                dir.display()
            ),
            Some(crate::error::Remedy::OtherFolder),
        ));
    }
    let (Some(policy), Some(evaluation)) = (policy_path(dir, report.job.kind), &run.evaluation)
    else {
        return Ok(None);
    };
    let eval_dir = dir.join(EVAL_DIR);
    match evaluation {
        EvalState::Finished { default: true } => return Ok(None),
        EvalState::Damaged(why) => damaged.push((eval_dir, why.clone())),
        _ => {}
    }
    if !policy.exists() {
        return Err(Error::refused(
            format!(
                "{} is a finished run without its saved policy {}, so it cannot be evaluated: \
                 remove the folder to run it again",
                dir.display(),
                policy.display()
            ),
            None,
        ));
    }
    Ok(Some(Work::Evaluate(policy)))
}

/// Run one job, configured by `cfg`, into its folder, replacing what pegrl wrote there.
fn run_job(out: &Path, job: &Job, cfg: &ExperimentConfig) -> Result<()> {
    let dir = run_dir(out, job.kind, job.seed);
    // A damaged or unfinished job's old files stay until its new folder is whole.
    let claimed = claim::claim_beside(&dir, FolderKind::Run, true, None)?;
    let result = run(cfg, &mut |_, _| {})?;
    write_run_and_evaluation(claimed.dir(), cfg, &result)?;
    claimed.commit()
}

/// What each job of this invocation needs, the damaged folders found, and the folder's own
/// record, if it has one.
type Plan = (Vec<(Job, ExperimentConfig, Work)>, Vec<(PathBuf, String)>, Option<Reproduction>);

/// Check every input of `opts` before the output folder is touched, and find what each job
/// of this invocation needs ([`work_of`]).
fn plan(opts: &ReproduceOptions, record: &Reproduction) -> Result<Plan> {
    let jobs = jobs(opts);
    let configs = jobs.iter().map(|job| job.config(opts)).collect::<Result<Vec<_>>>()?;
    let recorded = Reproduction::read(&opts.out)?;
    if let Some(r) = &recorded {
        r.check_same(record, &opts.out)?;
    }
    let inspection = inspect(&opts.out, Some(record))?;
    let mut todo = Vec::with_capacity(jobs.len());
    let mut damaged = Vec::new();
    for (job, cfg) in jobs.into_iter().zip(configs) {
        let report = inspection
            .jobs
            .iter()
            .find(|r| r.job == job)
            .expect("the record of the options holds every job of the options");
        if let Some(work) = work_of(report, &cfg, &mut damaged)? {
            todo.push((job, cfg, work));
        }
    }
    Ok((todo, damaged, recorded))
}

/// Whether the sweep of `cfg` over `grid` still has to run for `opts` (the whole of it
/// when unsharded, this shard's part of its constants when sharded), and then how many of
/// its constants are left: an interrupted sweep resumes, and one whose constants are all
/// finished still has its files to write.
fn sweep_todo(opts: &ReproduceOptions, cfg: &ExperimentConfig, grid: &[f64]) -> Option<usize> {
    if grid.is_empty() {
        return None;
    }
    match opts.shard {
        None => {
            let dir = opts.out.join(SWEEP_DIR);
            let left = grid.len().pow(3) - sweep::finished_cells(&dir, cfg, grid, true);
            (!sweep::sweep_finished(&dir, cfg, grid)).then_some(left)
        }
        Some(shard) => {
            let cells = sweep::part_cells(grid, shard);
            let dir = sweep::part_dir(&opts.out, shard);
            if cells.is_empty() || sweep::read_part(&dir, cfg, &cells).is_some() {
                return None;
            }
            Some(cells.len() - sweep::finished_of(&dir, cfg, &cells))
        }
    }
}

/// A reproduction's folder never has a `DONE` of its own: one there is a finished run,
/// evaluation, sweep or other folder of pegrl's, into which a reproduction would write its
/// job folders and tables.
fn refuse_a_finished_folder(out: &Path) -> Result<()> {
    if !out.join(DONE).is_file() {
        return Ok(());
    }
    let what = match crate::store::manifest::manifest(out) {
        Some(m) => format!("a finished {} folder", m.kind.what()),
        None => "a finished folder (DONE)".to_string(),
    };
    Err(Error::refused(
        format!(
            "{} is {what}, not a reproduction folder: a reproduction would write its job \
             folders and tables into it",
            out.display()
        ),
        Some(crate::error::Remedy::OtherFolder),
    ))
}

/// Run the reproduction described by `opts`: every job of its shard in parallel (rayon),
/// skipping finished run folders, then the sweep, or a shard's part of the sweep's
/// constants ([`sweep::part_cells`]). A finished learning run whose `eval/` is not its
/// default evaluation (missing, unfinished, damaged, or overwritten by an evaluation with
/// other options) has its saved policy evaluated again, without retraining; a finished run
/// whose files no longer match its manifest is run again (listed in
/// [`ReproduceSummary::damaged`]). `progress` is called with (jobs and constants finished
/// or skipped, of this invocation), from worker threads, once before any job and after
/// every job and constant.
///
/// Every job's configuration is resolved, the folder's `reproduction.toml` compared with
/// this one, and every finished folder checked before any job starts, so a bad overlay or
/// a folder of another configuration or dependency set stops the reproduction at once. On
/// the first failing job no new job starts; the error is returned once the running ones
/// end, and a restart resumes.
pub fn reproduce(
    opts: &ReproduceOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<ReproduceSummary> {
    opts.validate()?;
    refuse_a_finished_folder(&opts.out)?;
    let (sweep_cfg, grid) = opts.sweep()?;
    let record = Reproduction::of(opts, &grid, &sweep_cfg)?;
    let (todo, damaged, recorded) = plan(opts, &record)?;
    crate::io::prepare_out_dir(&opts.out)?;
    if recorded.is_none() {
        record.write(&opts.out)?;
    }
    let sweep_left = sweep_todo(opts, &sweep_cfg, &grid);
    let jobs_total = jobs(opts).len();
    let total = jobs_total + sweep_left.unwrap_or(0);
    let evaluated = todo.iter().filter(|(_, _, w)| matches!(w, Work::Evaluate(_))).count();
    let ran = todo.len() - evaluated;
    let done = AtomicUsize::new(jobs_total - todo.len());
    progress(jobs_total - todo.len(), total);
    let tick = || progress(done.fetch_add(1, Ordering::SeqCst) + 1, total);
    todo.par_iter().try_for_each(|(job, cfg, work)| {
        match work {
            Work::Run => run_job(&opts.out, job, cfg)?,
            Work::Evaluate(policy) => {
                let dir = run_dir(&opts.out, job.kind, job.seed);
                write_default_evaluation(&dir, cfg, &load_policy(policy)?)?;
            }
        }
        tick();
        Ok::<(), Error>(())
    })?;
    if sweep_left.is_some() {
        match opts.shard {
            None => {
                drop(sweep::run_sweep(&opts.out.join(SWEEP_DIR), &sweep_cfg, &grid, true, &tick)?)
            }
            Some(shard) => sweep::run_part(&opts.out, &sweep_cfg, &grid, shard, &tick)?,
        }
    }
    Ok(ReproduceSummary {
        jobs: jobs_total,
        ran,
        skipped: jobs_total - ran,
        evaluated,
        swept: sweep_left.is_some(),
        sharded: opts.shard.is_some(),
        damaged,
    })
}
