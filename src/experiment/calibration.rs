//! The gravity-compensation calibration behind the paper's Fig. 11: its series and figure,
//! written alike by `pegrl calibrate` into its own folder and by every reproduction.

use crate::config::overlay;
use crate::error::Result;
use crate::experiment::plot;
use crate::sim::calibrate::{CalibrationReport, run_calibration};
use crate::store::claim::claim_beside;
use crate::store::layout::{CALIBRATION_CSV, CALIBRATION_OUT_DIR, FIG11_STEM, FolderKind};
use crate::store::manifest;
use std::path::{Path, PathBuf};

/// The title of Fig. 11, wherever it is drawn.
pub const FIG11_TITLE: &str = "Fig. 11: gravity compensation of the F/T sensor";

/// Write the calibration series to `csv` and Fig. 11 to `<figure_stem>.png`/`.svg`: the raw
/// and the compensated free-space force of `report`.
pub fn write_files(report: &CalibrationReport, csv: &Path, figure_stem: &Path) -> Result<()> {
    report.write_csv(csv)?;
    let force = |rows: &[[f64; 6]]| rows.iter().map(|r| [r[0], r[1], r[2]]).collect::<Vec<_>>();
    plot::calibration_figure(
        &force(&report.raw),
        &force(&report.compensated),
        FIG11_TITLE,
        figure_stem,
    )
}

/// What `pegrl calibrate` is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrateOptions {
    /// Seed of the calibration poses and the sensor noise.
    pub seed: u64,
    /// An experiment file whose `[sensor]` and `[calibration]` sections are used.
    pub overlay: Option<PathBuf>,
    /// The calibration folder (default `runs/calibration`).
    pub out: Option<PathBuf>,
    /// Replace a calibration already in the folder (only the files pegrl wrote there).
    pub replace: bool,
}

impl CalibrateOptions {
    /// The calibration folder.
    pub fn out_dir(&self) -> PathBuf {
        self.out.clone().unwrap_or_else(|| PathBuf::from(CALIBRATION_OUT_DIR))
    }

    /// Claim the folder, run the calibration and write its folder: the series, Fig. 11,
    /// then `DONE`.
    pub fn run(&self) -> Result<CalibrationReport> {
        let cfg = overlay::resolve(None, self.overlay.as_deref())?;
        let out = self.out_dir();
        let claimed = claim_beside(&out, FolderKind::Calibration, self.replace, None)?;
        let dir = claimed.dir();
        crate::io::prepare_out_dir(dir)?;
        let report = run_calibration(&cfg.sensor, &cfg.calibration, self.seed)?;
        write_files(&report, &dir.join(CALIBRATION_CSV), &dir.join(FIG11_STEM))?;
        manifest::write(dir, FolderKind::Calibration, None)?;
        claimed.commit()?;
        Ok(report)
    }
}
