//! A regression check of a reproduction folder against an expectations file.

use crate::config::kind::ExperimentKind;
use crate::error::Result;
use crate::experiment::reproduce::state::inspect_own;
use crate::report::check::reuse::CheckPlan;
use crate::report::check::{CheckLine, check as check_bounds};
use crate::store::scan::read_runs;
use std::collections::BTreeMap;

/// What [`check`] found.
#[derive(Debug, Clone)]
pub struct CheckOutcome {
    /// One line per bound, in the file's order.
    pub lines: Vec<CheckLine>,
    /// The finished runs per experiment of the folder.
    pub runs: BTreeMap<ExperimentKind, usize>,
    /// The seeds the check asks for.
    pub seeds: usize,
}

impl CheckOutcome {
    /// Whether every bound held.
    pub fn passed(&self) -> bool {
        crate::report::check::all_pass(&self.lines)
    }

    /// Whether an experiment has another number of finished runs than the seeds asked for.
    pub fn short(&self) -> bool {
        ExperimentKind::ALL.iter().any(|k| self.runs.get(k).copied().unwrap_or(0) != self.seeds)
    }
}

/// Check the folder of `plan` (its reproduction, if the plan has one, already run): the
/// folder must read as one reproduction, then every bound is computed.
pub fn check(plan: &CheckPlan) -> Result<CheckOutcome> {
    let dir = &plan.dir;
    if dir.is_dir() {
        inspect_own(dir)?.refuse_reading()?;
    }
    let lines = check_bounds(dir, &plan.expectations)?;
    let runs = read_runs(dir)?.into_iter().map(|(k, r)| (k, r.len())).collect();
    Ok(CheckOutcome { lines, runs, seeds: plan.seeds })
}
