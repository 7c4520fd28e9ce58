//! `pegrl sweep`: every constant stiffness (K1, K2, K3) on a grid, so that a learned
//! variable stiffness can be judged against the best fixed one, chosen out of sample.
//!
//! Each constant is the `constant` experiment with `[constant] stiffness = [K1, K2, K3]`,
//! run for `episodes` episodes ([`SELECTION_EPISODES`] by default) on the selection starts
//! ([`SELECTION_SEED`] by default). The
//! best constant of the grid and the best single stiffness are chosen there, then scored
//! on the held-out evaluation starts ([`EVAL_SEED`](crate::config::EVAL_SEED),
//! [`EVAL_EPISODES`](crate::config::EVAL_EPISODES) episodes): exactly
//! what `pegrl eval` runs a saved policy on (the same calibration, the same start pose of
//! episode k). A learner's evaluation and the baseline's score therefore differ only in the
//! stiffness, and the baseline is not chosen on the episodes it is judged on (choosing the
//! maximum of 125 noisy scores on the scoring episodes flatters it).
//!
//! Outputs: `sweep.csv` (columns [`SWEEP_CSV_HEADER`], the selection scores),
//! `held_out.csv` (the same columns: the best constant, then the best single stiffness, on
//! the evaluation starts) and `sweep.png`/`.svg`, a heat map of the selection's mean reward
//! over K1 × K3 with one panel per K2 and the two constants it selects outlined (the
//! best constant in black, the best single stiffness in red).

mod choice;
mod figure;
mod finished;
mod parts;
mod resume;
mod run;
mod table;

use crate::config::ExperimentConfig;
use crate::config::SELECTION_EPISODES;
use crate::config::SELECTION_SEED;
use crate::config::overlay;
use crate::error::Result;
use crate::store::layout::SWEEP_OUT_DIR;
use std::path::PathBuf;

pub use choice::{best, best_uniform, read_held_out};
pub use figure::heat_map;
pub use finished::{FinishedSweep, read_finished};
pub use parts::{assemble, part_cells, part_dir, read_part, run_part};
pub(crate) use resume::finished_of;
pub use resume::{finished_cells, partial_record_text, sweep_finished};
pub use run::{SweepRun, base_config, constant_config, held_out, run_sweep, sweep, validate_grid};
pub use table::{SWEEP_CSV_HEADER, SweepRow, cells, grid_of, parse_csv, read_csv};

/// What `pegrl sweep` is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepOptions {
    /// The stiffness grid (default: the configuration's `discrete.stiffness_actions`).
    pub grid: Option<Vec<f64>>,
    /// Episodes per constant.
    pub episodes: usize,
    /// Seed of the start poses and the sensor on which the constants are compared and the
    /// best chosen (the held-out scores always use [`crate::config::EVAL_SEED`]).
    pub seed: u64,
    /// An experiment file whose physics and task the constants run under.
    pub overlay: Option<PathBuf>,
    /// The sweep folder (default `runs/sweep`).
    pub out: Option<PathBuf>,
    /// Replace a sweep already in the folder (only the files pegrl wrote there).
    pub replace: bool,
}

impl SweepOptions {
    /// The default grid, [`SELECTION_EPISODES`] episodes on the selection starts
    /// ([`SELECTION_SEED`]).
    pub fn new() -> Self {
        SweepOptions {
            grid: None,
            episodes: SELECTION_EPISODES,
            seed: SELECTION_SEED,
            overlay: None,
            out: None,
            replace: false,
        }
    }

    /// The sweep folder.
    pub fn out_dir(&self) -> PathBuf {
        self.out.clone().unwrap_or_else(|| PathBuf::from(SWEEP_OUT_DIR))
    }

    /// The configuration and the grid, both checked before anything is written.
    pub fn resolve(&self) -> Result<(ExperimentConfig, Vec<f64>)> {
        overlay::require_no_experiment(
            self.overlay.as_deref(),
            "a sweep runs the constant experiment (its physics and task are taken from the file)",
        )?;
        let cfg = base_config(self.overlay.as_deref(), self.episodes, self.seed)?;
        let grid = self.grid.clone().unwrap_or_else(|| cfg.discrete.stiffness_actions.clone());
        validate_grid(&grid, &cfg, "grid")?;
        Ok((cfg, grid))
    }
}

impl SweepOptions {
    /// Resolve, check, and run the sweep into its folder ([`run_sweep`]: an interrupted sweep
    /// of the same configuration resumes); the folder and what ran. `progress` is called
    /// once per constant run.
    pub fn run(&self, progress: &(dyn Fn() + Sync)) -> Result<(PathBuf, SweepRun)> {
        let (cfg, grid) = self.resolve()?;
        let out = self.out_dir();
        crate::io::prepare_out_dir(&out)?;
        let run = run_sweep(&out, &cfg, &grid, self.replace, progress)?;
        Ok((out, run))
    }

    /// How many constants of this sweep its folder already holds finished, which [`run`]
    /// will not run again ([`finished_cells`]).
    ///
    /// [`run`]: SweepOptions::run
    pub fn finished_cells(&self) -> Result<usize> {
        let (cfg, grid) = self.resolve()?;
        Ok(finished_cells(&self.out_dir(), &cfg, &grid, self.replace))
    }
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions::new()
    }
}

#[cfg(test)]
mod tests {
    use super::resume::PartialRecord;
    use super::*;
    use crate::config::kind::ExperimentKind;
    use crate::draw::Outline;
    use crate::error::Error;
    use crate::store::layout::{CONFIG, DONE, SWEEP_CSV, SWEEP_PARTIAL, SWEEP_PARTIAL_DEPENDS};
    use crate::store::record::Table;
    use std::path::Path;

    fn row(k: [f64; 3], reward: f64, success: f64) -> SweepRow {
        SweepRow {
            k1: k[0],
            k2: k[1],
            k3: k[2],
            episodes: 10,
            success_rate: success,
            mean_steps: 5.0,
            mean_reward: reward,
            force_limit: 0,
            bottomed: 0,
            step_limit: 0,
            max_force_n: 1.0,
        }
    }

    #[test]
    fn best_is_the_highest_mean_reward() {
        let rows = [row([1.0; 3], -3.0, 1.0), row([4.0; 3], -2.0, 0.9), row([0.1; 3], -2.5, 1.0)];
        assert_eq!(best(&rows).unwrap().k1, 4.0);
        assert!(best(&[]).is_none());
    }

    #[test]
    fn bad_grids_are_named_errors() {
        let base = ExperimentConfig::defaults(ExperimentKind::Constant);
        for (grid, needle) in [
            (vec![], "empty"),
            (vec![1.0, 0.5], "increasing"),
            (vec![1.0, 1.0], "increasing"),
            (vec![0.01], "outside"),
            (vec![f64::NAN], "outside"),
            (vec![9.0], "outside"),
        ] {
            let e = validate_grid(&grid, &base, "grid").unwrap_err();
            assert!(matches!(e, Error::Argument { argument: "grid", .. }), "{e:?}");
            assert!(e.to_string().contains(needle), "{grid:?}: {e}");
        }
        validate_grid(&[0.1, 1.0, 4.0], &base, "grid").unwrap();
    }

    #[test]
    fn csv_round_trips_and_a_partial_grid_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(SWEEP_CSV);
        let grid = [0.1, 1.0];
        let mut rows = Vec::new();
        for &a in &grid {
            for &b in &grid {
                for &c in &grid {
                    rows.push(row([a, b, c], -a - b - c, 1.0));
                }
            }
        }
        std::fs::write(&path, SweepRow::csv(&rows, &path).unwrap()).unwrap();
        assert_eq!(read_csv(&path).unwrap(), rows);
        std::fs::write(&path, SweepRow::csv(&rows[..7], &path).unwrap()).unwrap();
        let e = read_csv(&path).unwrap_err().to_string();
        assert!(e.contains("full") && e.contains("sweep.csv"), "{e}");
    }

    /// A sweep small enough for a test: one episode per constant over the grid {1, 2}.
    fn small() -> (ExperimentConfig, Vec<f64>) {
        (base_config(None, 1, SELECTION_SEED).unwrap(), vec![1.0, 2.0])
    }

    fn bytes(dir: &Path) -> Vec<(String, Vec<u8>)> {
        let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
            .unwrap()
            .flatten()
            .map(|e| {
                (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap())
            })
            .collect();
        files.sort();
        files
    }

    #[test]
    fn an_interrupted_sweep_resumes_its_unfinished_constants_only_to_the_same_bytes() {
        let (cfg, grid) = small();
        let tmp = tempfile::tempdir().unwrap();
        let whole = tmp.path().join("whole");
        let run = run_sweep(&whole, &cfg, &grid, false, &|| {}).unwrap();
        assert_eq!((run.resumed, run.rows.len()), (0, 8));
        // What a sweep killed after three constants leaves: its configuration and the rows
        // of the three, in the order they finished.
        let cut = tmp.path().join("cut");
        std::fs::create_dir(&cut).unwrap();
        std::fs::write(cut.join(CONFIG), cfg.to_toml()).unwrap();
        let partial = cut.join(SWEEP_PARTIAL);
        let finished = [run.rows[5].clone(), run.rows[0].clone(), run.rows[2].clone()];
        std::fs::write(&partial, SweepRow::csv(&finished, &partial).unwrap()).unwrap();
        // Rows without the record of the build and machine they ran on, or of another
        // build, are never mixed with this one's.
        let e = run_sweep(&cut, &cfg, &grid, false, &|| panic!("ran")).unwrap_err().to_string();
        assert!(e.contains("cannot be resumed") && e.contains(SWEEP_PARTIAL_DEPENDS), "{e}");
        let depends = cut.join(SWEEP_PARTIAL_DEPENDS);
        let mut other = PartialRecord::of(Vec::new());
        other.pegrl = "0.0.1".into();
        std::fs::write(&depends, toml::to_string(&other).unwrap()).unwrap();
        let e = run_sweep(&cut, &cfg, &grid, false, &|| panic!("ran")).unwrap_err().to_string();
        assert!(e.contains("its rows ran under pegrl 0.0.1"), "{e}");
        // A record of this build that does not vouch for the rows: refused too.
        std::fs::write(&depends, partial_record_text(&finished[..2]).unwrap()).unwrap();
        let e = run_sweep(&cut, &cfg, &grid, false, &|| panic!("ran")).unwrap_err().to_string();
        assert!(e.contains("is not one this sweep wrote"), "{e}");
        std::fs::write(&depends, partial_record_text(&finished).unwrap()).unwrap();
        assert_eq!(finished_cells(&cut, &cfg, &grid, false), 3);
        let ran = std::sync::atomic::AtomicUsize::new(0);
        let tick = || {
            ran.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        };
        let resumed = run_sweep(&cut, &cfg, &grid, false, &tick).unwrap();
        assert_eq!(ran.into_inner(), 5, "the three finished constants are not run again");
        assert_eq!(resumed.resumed, 3);
        assert!(!cut.join(SWEEP_PARTIAL).exists() && !depends.exists());
        assert_eq!(bytes(&cut), bytes(&whole), "every file, DONE included, as if never cut");
        // Into the finished folder again: nothing runs, nothing is written.
        let again = run_sweep(&cut, &cfg, &grid, false, &|| panic!("ran a constant")).unwrap();
        assert!(again.already_finished);
        assert_eq!(again.rows, run.rows);
    }

    #[test]
    fn a_sweep_of_other_settings_into_a_sweep_folder_is_refused_naming_what_differs() {
        let (cfg, grid) = small();
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("s");
        run_sweep(&dir, &cfg, &grid, false, &|| {}).unwrap();
        let before = bytes(&dir);
        let other_episodes = constant_config(&cfg, cfg.constant.stiffness, 2, cfg.run.seed);
        for (c, g, needle) in [
            (&cfg, vec![1.0, 4.0], "of another grid: 1,2 there, 1,4 now"),
            (&other_episodes, grid.clone(), "run.episodes = 1 there, 2 now"),
        ] {
            let e = run_sweep(&dir, c, &g, false, &|| panic!("ran a constant")).unwrap_err();
            assert!(matches!(
                e,
                Error::Refused { remedy: Some(crate::error::Remedy::Replace), .. }
            ));
            let e = e.to_string();
            assert!(e.contains(&dir.display().to_string()) && e.contains(needle), "{e}");
        }
        assert_eq!(bytes(&dir), before, "a refusal touches nothing");
        // An interrupted sweep of another seed, or with a constant outside the grid, is no
        // sweep to resume either.
        std::fs::remove_file(dir.join(DONE)).unwrap();
        let other_seed = constant_config(&cfg, cfg.constant.stiffness, 1, cfg.run.seed + 1);
        let e = run_sweep(&dir, &other_seed, &grid, false, &|| {}).unwrap_err().to_string();
        assert!(e.contains("cannot be resumed") && e.contains("run.seed = 2000000 there"), "{e}");
        let e = run_sweep(&dir, &cfg, &[1.0], false, &|| {}).unwrap_err().to_string();
        assert!(e.contains("constant [1.0, 1.0, 2.0], outside the grid 1 asked for"), "{e}");
        // --force starts over.
        let replaced = run_sweep(&dir, &cfg, &[1.0], true, &|| {}).unwrap();
        assert_eq!(replaced.rows.len(), 1);
    }

    #[test]
    fn the_heat_map_outlines_the_two_selected_constants_only() {
        let grid = [0.1, 1.0, 4.0];
        // Most constants fail in some episodes, as in a real sweep: that is no outline.
        let rows: Vec<SweepRow> = cells(&grid)
            .into_iter()
            .map(|k| {
                let reward = if k == [4.0, 1.0, 0.1] { -1.0 } else { -5.0 - k[0] - k[1] - k[2] };
                row(k, if k == [1.0; 3] { -2.0 } else { reward }, 0.5)
            })
            .collect();
        let map = heat_map(&rows);
        let outlined: Vec<(usize, usize, usize, Outline)> = map
            .panels
            .iter()
            .enumerate()
            .flat_map(|(p, panel)| {
                panel.cells.iter().enumerate().flat_map(move |(r, row)| {
                    row.iter().enumerate().map(move |(c, cell)| (p, r, c, cell.outline))
                })
            })
            .filter(|(.., o)| *o != Outline::None)
            .collect();
        // Panels are K2, rows K3, columns K1.
        assert_eq!(outlined, [(1, 0, 2, Outline::Primary), (1, 1, 1, Outline::Secondary)]);
        assert!(map.outline_legend.contains("best constant"), "{}", map.outline_legend);
        // One constant both: one cell, both outlines.
        let uniform_best: Vec<SweepRow> = rows
            .iter()
            .map(|r| {
                if r.stiffness() == [4.0, 1.0, 0.1] {
                    row(r.stiffness(), -9.0, 0.5)
                } else {
                    r.clone()
                }
            })
            .collect();
        let both = heat_map(&uniform_best);
        let marks: Vec<Outline> = both
            .panels
            .iter()
            .flat_map(|p| p.cells.iter().flatten().map(|c| c.outline))
            .filter(|o| *o != Outline::None)
            .collect();
        assert_eq!(marks, [Outline::Both]);
    }
}
