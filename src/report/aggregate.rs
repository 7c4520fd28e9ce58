//! What a reproduction makes of its finished runs once they are all there: the aggregate
//! figures, the gravity-compensation figure and Table 3 — the same function for an
//! unsharded reproduction and for the merge of a sharded one, so the same bytes.
//!
//! - `DIR/figures/aggregate-<experiment>.{png,svg}`: mean over seeds with a 95 % bootstrap
//!   band (Figs 7–9, 12 style);
//! - `DIR/figures/trajectory-<experiment>.{png,svg}`: force and depth against adjustment
//!   step for the last episode of the lowest seed;
//! - `DIR/figures/fig11-gravity-compensation.{png,svg}` and `DIR/calibration.csv`: raw and
//!   compensated free-space force (Fig. 11);
//! - `DIR/table3.md`, `DIR/table3.csv`: Table 3 ([`mod@crate::report::table3`]).

use crate::config::kind::ExperimentKind;
use crate::error::Result;
use crate::experiment::calibration;
use crate::experiment::plot::{self, EpisodeBands, Quantity};
use crate::io::{create_dir_all, remove_stale_temporaries};
use crate::report::stats::{TABLE_CONFIDENCE, TABLE_RESAMPLES, bootstrap_mean_band, bootstrap_rng};
use crate::report::table3::{Baseline, RunSummary, Table3};
use crate::sim::calibrate::{CalibrationConfig, run_calibration};
use crate::sim::sensor::SensorConfig;
use crate::store::layout::{CALIBRATION_CSV, FIG11_STEM, FIGURES_DIR, STEPS};
use crate::store::record::{EpisodeRecord, read_steps};
use crate::store::scan::{RunFolder, read_runs};
use rand::Rng;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Bootstrap stream purposes of the aggregate figures: `FIGURE_STREAM + experiment index`,
/// clear of the Table 3 cells (`experiment index × 100 + cell`, below 500).
const FIGURE_STREAM: u64 = 10_000;

/// Seed of the calibration behind Fig. 11.
pub const CALIBRATION_SEED: u64 = 1;

/// What [`aggregate`] wrote.
#[derive(Debug, Clone)]
pub struct Aggregate {
    /// Figure stems written (each as `.png` and `.svg`).
    pub figures: Vec<PathBuf>,
    /// The calibration series of Fig. 11.
    pub calibration_csv: PathBuf,
    /// `table3.md` and `table3.csv`.
    pub table_files: (PathBuf, PathBuf),
    /// Table 3 itself.
    pub table: Table3,
}

/// The mean over `runs` of each quantity of the episode figure per episode with its 95 %
/// percentile bootstrap band ([`TABLE_RESAMPLES`] resamples per episode, drawn from `rng`).
/// Runs are aligned by position: the i-th record of every run is episode i + 1; runs of
/// unequal length are averaged over the runs that reached an episode.
pub fn episode_bands<R: Rng + ?Sized>(runs: &[Vec<EpisodeRecord>], rng: &mut R) -> EpisodeBands {
    // In the order of the figure's panels, so each band draws from the stream where it
    // always did.
    let bands = Quantity::ALL.map(|q| {
        let series: Vec<Vec<f64>> =
            runs.iter().map(|run| run.iter().map(|r| q.of(r)).collect()).collect();
        bootstrap_mean_band(&series, TABLE_RESAMPLES, TABLE_CONFIDENCE, rng)
    });
    EpisodeBands { seeds: runs.len(), bands }
}

/// The aggregate and trajectory figures of `kind`'s runs `folders` into `fig_dir`; their
/// stems.
fn experiment_figures(
    fig_dir: &Path,
    kind: ExperimentKind,
    folders: &[RunFolder],
) -> Result<Vec<PathBuf>> {
    let Some(first) = folders.first() else { return Ok(Vec::new()) };
    let success_depth = first.config.task.success_depth_mm;
    let series: Vec<_> = folders.iter().map(|r| r.episodes.clone()).collect();
    let stem = fig_dir.join(format!("aggregate-{kind}"));
    let title = format!("{} — mean of {} seeds", kind.figure_title(), folders.len());
    let bands = episode_bands(&series, &mut bootstrap_rng(FIGURE_STREAM + kind.index()));
    plot::aggregate_figure(&bands, &title, &stem, success_depth)?;
    let mut figures = vec![stem];
    let steps = read_steps(&first.path.join(STEPS))?;
    if let Some(last) = steps.last().map(|s| s.episode) {
        let episode: Vec<_> = steps.into_iter().filter(|s| s.episode == last).collect();
        let stem = fig_dir.join(format!("trajectory-{kind}"));
        let title = format!("{} — seed {}, episode {last}", kind.figure_title(), first.seed);
        plot::trajectory_figure_with_success_depth(&episode, &title, &stem, success_depth)?;
        figures.push(stem);
    }
    Ok(figures)
}

/// Draw the figures and write Table 3 from every finished run under `out` (whichever shard
/// wrote it): `figures/aggregate-<exp>`, `figures/trajectory-<exp>` (last episode of the
/// lowest seed), `figures/fig11-gravity-compensation` with `calibration.csv` (default sensor
/// and calibration, seed [`CALIBRATION_SEED`]), `table3.md` and `table3.csv`.
pub fn aggregate(out: &Path) -> Result<Aggregate> {
    let runs = read_runs(out)?;
    let fig_dir = out.join(FIGURES_DIR);
    create_dir_all(&fig_dir)?;
    // Only the aggregation writes here, so the temporary files of a killed one are its own.
    remove_stale_temporaries(&fig_dir);
    remove_stale_temporaries(out);
    let mut figures = Vec::new();
    for (&kind, folders) in &runs {
        figures.extend(experiment_figures(&fig_dir, kind, folders)?);
    }
    let report =
        run_calibration(&SensorConfig::default(), &CalibrationConfig::default(), CALIBRATION_SEED)?;
    let calibration_csv = out.join(CALIBRATION_CSV);
    let stem = fig_dir.join(FIG11_STEM);
    calibration::write_files(&report, &calibration_csv, &stem)?;
    figures.push(stem);
    let summaries: BTreeMap<ExperimentKind, Vec<RunSummary>> = runs
        .iter()
        .map(|(&k, folders)| (k, folders.iter().map(RunSummary::of_folder).collect()))
        .collect();
    let baseline = Baseline::read(out)?;
    if let Some(b) = &baseline {
        b.check_matches(&runs)?;
    }
    let table = Table3::from_summaries(&summaries).with_baseline(baseline);
    let table_files = table.write(out)?;
    Ok(Aggregate { figures, calibration_csv, table_files, table })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::table3::summary::tests::records;

    /// The bands of a seed's stream are the same every time, and another stream's differ.
    #[test]
    fn the_bands_are_reproducible_from_their_stream() {
        // Twelve seeds of varied steps: their resampled means spread over many values, so
        // another stream draws another interval.
        let runs: Vec<_> = (0..12)
            .map(|s| {
                records(&[5 + (7 * s) % 11, 8 + s % 5, 7 + s % 2, 6], &[true, false, true, true])
            })
            .collect();
        let a = episode_bands(&runs, &mut bootstrap_rng(FIGURE_STREAM));
        let b = episode_bands(&runs, &mut bootstrap_rng(FIGURE_STREAM));
        assert_eq!(a, b);
        assert_eq!(a.seeds, 12);
        assert_eq!(a.bands[1].len(), 4);
        let (mean, lo, hi) = a.bands[1][0];
        assert!(lo <= mean && mean <= hi && lo < hi, "{:?}", a.bands[1][0]);
        assert_ne!(a, episode_bands(&runs, &mut bootstrap_rng(FIGURE_STREAM + 1)));
    }
}
