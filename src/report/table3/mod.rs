//! Table 3, read from run folders.
//!
//! A reproduction folder holds one run folder per experiment and seed,
//! `DIR/<experiment>/seed-<k>/`, which [`crate::store::scan`] finds, whichever
//! process or shard wrote it, so merging the folders of several shards needs no step of its
//! own. Each run is condensed into a [`RunSummary`] ([`summary`]); [`Table3`] aggregates
//! the runs per experiment (means with 95 % percentile bootstrap intervals, medians and IQR
//! over seeds) and sets the paper's rows ([`paper`]) and the best constants of the sweep
//! ([`baseline`]) beside ours; [`render`] and [`files`] write it. The regression guard
//! built on the same summaries is [`mod@crate::report::check`].

pub mod baseline;
pub mod files;
pub mod paper;
pub mod render;
pub mod summary;

pub use baseline::Baseline;
pub use files::TABLE3_CSV_HEADER;
pub use paper::{PaperRow, paper_rows};
pub use summary::{Estimate, OurRow, RunSummary, collect};

use crate::config::kind::ExperimentKind;
use crate::error::{Error, Result};
use crate::report::stats::ConvergenceRule;
use crate::store::layout::{DONE, ROBUSTNESS_DIR, ROBUSTNESS_MD};
use crate::store::scan::read_runs;
use std::collections::BTreeMap;
use std::path::Path;

/// Table 3: our rows, the paper's rows beside them, and the definition it rests on.
#[derive(Debug, Clone, PartialEq)]
pub struct Table3 {
    /// Our rows, in the order of [`ExperimentKind::ALL`].
    pub ours: Vec<OurRow>,
    /// The paper's rows.
    pub paper: Vec<PaperRow>,
    /// The convergence definition used.
    pub rule: ConvergenceRule,
    /// The constant-stiffness sweep on the held-out start poses, when the folder has one.
    pub baseline: Option<Baseline>,
}

impl Table3 {
    /// The table of the given summaries (experiments with no runs are left out).
    pub fn from_summaries(runs: &BTreeMap<ExperimentKind, Vec<RunSummary>>) -> Self {
        let ours = ExperimentKind::ALL
            .into_iter()
            .filter_map(|k| runs.get(&k).filter(|r| !r.is_empty()).map(|r| OurRow::of(k, r)))
            .collect();
        Table3 { ours, paper: paper_rows(), rule: ConvergenceRule::default(), baseline: None }
    }

    /// The same table with the sweep's baseline.
    pub fn with_baseline(self, baseline: Option<Baseline>) -> Self {
        Table3 { baseline, ..self }
    }
}

/// The line `pegrl compare` prints after Table 3 when `dir` holds a robustness table.
pub fn robustness_pointer(dir: &Path) -> Option<String> {
    let md = dir.join(ROBUSTNESS_DIR).join(ROBUSTNESS_MD);
    md.is_file().then(|| {
        format!(
            // The path on its own line: a compact table on a terminal keeps to its width.
            "Robustness under shifted starts and physics, with the paper's claims:\n{}",
            md.display()
        )
    })
}

/// Refuse a reproduction folder `dir` in which `found` finished runs were found (none).
pub fn require_runs(dir: &Path, found: usize) -> Result<()> {
    if found > 0 {
        return Ok(());
    }
    let names: Vec<&str> = ExperimentKind::ALL.iter().map(|k| k.name()).collect();
    Err(Error::Other(format!(
        "{}: no finished run: looked for <experiment>/seed-<k>/ folders holding a `{}` marker, \
         <experiment> one of {} (is this a reproduction folder, and has it finished?)",
        dir.display(),
        DONE,
        names.join(", ")
    )))
}

/// Table 3 from the finished run folders under `dir` (all seeds found, shards merged). A
/// folder without any finished run is an error.
pub fn table3(dir: &Path) -> Result<Table3> {
    let runs = read_runs(dir)?;
    require_runs(dir, runs.values().map(Vec::len).sum())?;
    let baseline = Baseline::read(dir)?;
    if let Some(b) = &baseline {
        b.check_matches(&runs)?;
    }
    let summaries =
        runs.iter().map(|(&k, f)| (k, f.iter().map(RunSummary::of_folder).collect())).collect();
    Ok(Table3::from_summaries(&summaries).with_baseline(baseline))
}
