//! A reproduction end to end, the merge of a sharded one, and the robustness table.

use crate::config::EVAL_EPISODES;
use crate::error::{Error, Result};
use crate::experiment::reproduce::state::{SweepState, inspect, inspect_own};
use crate::experiment::reproduce::{self, ReproduceOptions, ReproduceSummary};
use crate::experiment::robustness::{self as evaluations, RobustnessOptions, RobustnessRun};
use crate::experiment::sweep;
use crate::report::aggregate::{Aggregate, aggregate};
use crate::report::robustness::{self as table, RobustnessFiles};
use crate::report::table3::{Table3, table3};
use crate::store::layout::SWEEP_DIR;
use std::path::Path;
use std::time::{Duration, Instant};

/// What a long workflow tells its caller as it goes: each stage by name and size, then how
/// far it is. Called from worker threads.
pub trait Stages: Sync {
    /// A stage of `total` steps begins: `reproduce`, `robustness`.
    fn stage(&self, name: &'static str, total: usize);
    /// `done` of `total` steps of the current stage are done.
    fn advance(&self, done: usize, total: usize);
}

/// What [`robustness`] made.
#[derive(Debug, Clone)]
pub struct RobustnessOutcome {
    /// The evaluations.
    pub run: RobustnessRun,
    /// The table's files and rows.
    pub files: RobustnessFiles,
    /// How long it took.
    pub elapsed: Duration,
}

/// What [`reproduce()`] did.
#[derive(Debug, Clone)]
pub struct ReproduceOutcome {
    /// The runs and the sweep.
    pub summary: ReproduceSummary,
    /// How long they took.
    pub elapsed: Duration,
    /// The figures and Table 3 (not of a shard).
    pub aggregate: Option<Aggregate>,
    /// The robustness table, when asked for (not of a shard).
    pub robustness: Option<RobustnessOutcome>,
}

/// Every job and the sweep of `opts` ([`reproduce::reproduce`]); unless a shard, then the
/// aggregate figures and Table 3, and when `with_robustness` the robustness table of the
/// default evaluation's episodes.
pub fn reproduce(
    opts: &ReproduceOptions,
    with_robustness: bool,
    stages: &dyn Stages,
) -> Result<ReproduceOutcome> {
    let started = Instant::now();
    stages.stage("reproduce", reproduce::jobs(opts).len());
    let summary = reproduce::reproduce(opts, &|done, total| stages.advance(done, total))?;
    let elapsed = started.elapsed();
    if summary.sharded {
        return Ok(ReproduceOutcome { summary, elapsed, aggregate: None, robustness: None });
    }
    let aggregate = Some(aggregate(&opts.out)?);
    let robustness = match with_robustness {
        true => Some(robustness(&opts.out, EVAL_EPISODES, stages)?),
        false => None,
    };
    Ok(ReproduceOutcome { summary, elapsed, aggregate, robustness })
}

/// Make the figures and Table 3 of the sharded reproduction in `dir` from its shards'
/// folders, running no training and no evaluation: refused, naming what is missing and its
/// shard, unless the checker of its state finds every job of its `reproduction.toml`
/// finished and intact, of the recorded configuration, with its default evaluation, no
/// finished run outside the job list, one dependency set, and the sweep whole or in every
/// shard's part, which is then assembled into `sweep/` as an unsharded sweep writes it.
pub fn merge(dir: &Path) -> Result<Aggregate> {
    let record = reproduce::Reproduction::read(dir)?.ok_or_else(|| {
        Error::refused(
            format!(
                "{} has no reproduction.toml: merge needs the job list that a reproduction \
                 writes when it starts (a reproduction made before it can be finished with an \
                 unsharded `pegrl reproduce` of the same options)",
                dir.display()
            ),
            None,
        )
    })?;
    let inspection = inspect(dir, Some(&record))?;
    inspection.refuse_merging()?;
    if let SweepState::Parts { config, rows } = inspection.sweep {
        sweep::assemble(&dir.join(SWEEP_DIR), &config, &record.sweep_grid, rows)?;
    }
    aggregate(dir)
}

/// Evaluate every method of the reproduction in `dir` under every robustness condition,
/// `episodes` episodes each, and write the table: refused, as `compare` refuses it, when
/// the checker of the reproduction's state finds a problem (a job of its record missing,
/// unfinished or damaged among them).
pub fn robustness(dir: &Path, episodes: usize, stages: &dyn Stages) -> Result<RobustnessOutcome> {
    // A job of the record missing, unfinished or damaged is refused as `compare` refuses
    // it: a table of the seeds that happen to be there would not say which it left out.
    if dir.is_dir() {
        inspect_own(dir)?.refuse_reading()?;
    }
    let opts = RobustnessOptions { dir: dir.to_path_buf(), episodes };
    let started = Instant::now();
    let total = evaluations::count(&opts)?;
    stages.stage("robustness", total);
    let done = std::sync::atomic::AtomicUsize::new(0);
    let run = evaluations::robustness(&opts, &|| {
        let n = done.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
        stages.advance(n, total);
    })?;
    let files = table::write(dir, &run)?;
    Ok(RobustnessOutcome { run, files, elapsed: started.elapsed() })
}

/// Table 3 of the reproduction folder `dir`, once the checker of its state finds nothing
/// that keeps it from being read as one reproduction.
pub fn compare(dir: &Path) -> Result<Table3> {
    if dir.is_dir() {
        inspect_own(dir)?.refuse_reading()?;
    }
    table3(dir)
}
