//! The honest baseline of Table 3: the best constant stiffnesses of the reproduction's
//! sweep, chosen on its selection starts and scored on the start poses of every saved
//! policy's evaluation.

use crate::config::ExperimentConfig;
use crate::config::kind::ExperimentKind;
use crate::error::{Error, Result};
use crate::experiment::sweep::{self, SweepRow};
use crate::store::layout::SWEEP_DIR;
use crate::store::scan::RunFolder;
use std::collections::BTreeMap;
use std::path::Path;

/// The honest baseline of Table 3: the best constant stiffnesses of the sweep
/// (`<dir>/sweep/`, [`crate::experiment::sweep`]), chosen on the sweep's selection starts,
/// scored on the start poses of every saved policy's evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct Baseline {
    /// The best constant of the whole grid (K1, K2, K3 free), scored on the evaluation
    /// starts: DDPG's comparison.
    pub best: SweepRow,
    /// The best constant with one stiffness on every axis, scored on the evaluation starts:
    /// SARSA's comparison (its action).
    pub best_uniform: SweepRow,
    /// The two as the sweep's selection scored them (on its own starts), in that order.
    pub selected: [SweepRow; 2],
    /// Constants swept.
    pub constants: usize,
    /// Episodes per constant.
    pub episodes: usize,
    /// The stiffness grid.
    pub grid: Vec<f64>,
    /// The sweep's configuration (task and physics of every constant, its seed), when it
    /// was read from a sweep folder.
    pub config: Option<ExperimentConfig>,
}

impl Baseline {
    /// The baseline of the sweep in `dir/sweep/`, if it is finished; an unreadable
    /// `sweep.csv` or `held_out.csv` under a `DONE` is an error.
    pub fn read(dir: &Path) -> Result<Option<Self>> {
        let Some(sweep) = sweep::read_finished(&dir.join(SWEEP_DIR))? else { return Ok(None) };
        Ok(Self::of(&sweep.rows, sweep.held_out)
            .map(|b| Baseline { config: Some(sweep.config), ..b }))
    }

    /// Refuse a sweep whose task or physics differ from the runs it is compared with (all
    /// but the run section, the constant's own stiffness and the learners' settings).
    pub fn check_matches(&self, runs: &BTreeMap<ExperimentKind, Vec<RunFolder>>) -> Result<()> {
        let Some(sweep) = &self.config else { return Ok(()) };
        for folders in runs.values() {
            let Some(run) = folders.first() else { continue };
            if run.config.env_config() != sweep.env_config() {
                return Err(Error::Other(format!(
                    "the sweep in {} ran under another task or physics than the run {}: \
                     it cannot be their baseline (run the sweep again, or remove it)",
                    SWEEP_DIR,
                    run.path.display()
                )));
            }
        }
        Ok(())
    }

    /// The baseline of the sweep rows `rows` whose choices scored `held_out` on the
    /// evaluation starts (best, then best uniform; none for no rows).
    pub fn of(rows: &[SweepRow], held_out: [SweepRow; 2]) -> Option<Self> {
        let selected = [sweep::best(rows)?.clone(), sweep::best_uniform(rows)?.clone()];
        let [best, best_uniform] = held_out;
        Some(Baseline {
            best,
            best_uniform,
            selected,
            constants: rows.len(),
            episodes: rows[0].episodes,
            grid: sweep::grid_of(rows),
            config: None,
        })
    }

    /// The seed of the sweep's selection starts, when its configuration is known.
    pub fn seed(&self) -> Option<u64> {
        self.config.as_ref().map(|c| c.run.seed)
    }

    /// The comparison constant of `kind`'s saved policy: the best uniform one for SARSA
    /// (one stiffness on every axis, as its action), the best of the grid otherwise.
    pub fn for_experiment(&self, kind: ExperimentKind) -> &SweepRow {
        match kind {
            ExperimentKind::Sarsa => &self.best_uniform,
            _ => &self.best,
        }
    }
}
