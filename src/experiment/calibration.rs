//! The gravity-compensation calibration behind the paper's Fig. 11: its series and figure,
//! written alike by `pegrl calibrate` into its own folder and by every reproduction.

use crate::config::overlay;
use crate::error::Result;
use crate::experiment::plot;
use crate::sim::calibrate::{CalibrationReport, run_calibration};
use crate::store::claim::claim_beside;
use crate::store::layout::{CALIBRATION_CSV, CALIBRATION_OUT_DIR, FIG11_STEM, FolderKind};
use crate::store::manifest;
use crate::store::record::csv_bytes;
use std::path::{Path, PathBuf};

/// The title of Fig. 11, wherever it is drawn.
pub const FIG11_TITLE: &str = "Fig. 11: gravity compensation of the F/T sensor";

/// Column names of the calibration CSV.
pub const CALIBRATION_CSV_HEADER: [&str; 13] = [
    "sample", "raw_fx", "raw_fy", "raw_fz", "raw_mx", "raw_my", "raw_mz", "comp_fx", "comp_fy",
    "comp_fz", "comp_mx", "comp_my", "comp_mz",
];

/// Write the validation series of `report` to `path` atomically: one row per reading,
/// columns [`CALIBRATION_CSV_HEADER`] (sample index from 0; forces in N, torques in N·m,
/// sensor frame; numbers in Rust's shortest round-trip form).
pub fn write_csv(report: &CalibrationReport, path: &Path) -> Result<()> {
    // Cells formatted by `Display`, not serialized: a whole number is written `3`, not `3.0`,
    // as calibration.csv has always had it.
    let rows: Vec<Vec<String>> = (report.raw.iter().zip(&report.compensated).enumerate())
        .map(|(i, (raw, comp))| {
            std::iter::once(i.to_string())
                .chain(raw.iter().chain(comp).map(|v| v.to_string()))
                .collect()
        })
        .collect();
    crate::io::write_atomic(path, &csv_bytes(path, &CALIBRATION_CSV_HEADER, &rows)?)
}

/// Write the calibration series to `csv` and Fig. 11 to `<figure_stem>.png`/`.svg`: the raw
/// and the compensated free-space force of `report`.
pub fn write_files(report: &CalibrationReport, csv: &Path, figure_stem: &Path) -> Result<()> {
    write_csv(report, csv)?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::calibrate::CalibrationConfig;
    use crate::sim::sensor::SensorConfig;

    #[test]
    fn same_seed_same_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b, c) =
            (dir.path().join("a.csv"), dir.path().join("b.csv"), dir.path().join("c.csv"));
        let cfg = CalibrationConfig { poses: 12, max_tilt_deg: 20.0, validation_samples: 30 };
        let sensor = SensorConfig::default();
        let r1 = run_calibration(&sensor, &cfg, 5).unwrap();
        let r2 = run_calibration(&sensor, &cfg, 5).unwrap();
        let r3 = run_calibration(&sensor, &cfg, 6).unwrap();
        write_csv(&r1, &a).unwrap();
        write_csv(&r2, &b).unwrap();
        write_csv(&r3, &c).unwrap();
        let (ba, bb, bc) =
            (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap(), std::fs::read(&c).unwrap());
        assert_eq!(ba, bb);
        assert_ne!(ba, bc);
        assert_eq!(r1.summary(), r2.summary());
        // Only the three result files: no temporary left behind.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 3);
    }

    #[test]
    fn csv_holds_the_validation_series() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("calibration.csv");
        let cfg = CalibrationConfig { poses: 10, max_tilt_deg: 25.0, validation_samples: 7 };
        let report = run_calibration(&SensorConfig::default(), &cfg, 9).unwrap();
        write_csv(&report, &path).unwrap();
        let mut reader = csv::Reader::from_path(&path).unwrap();
        let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
        assert_eq!(header, CALIBRATION_CSV_HEADER);
        let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.unwrap()).collect();
        assert_eq!(rows.len(), 7);
        for (i, row) in rows.iter().enumerate() {
            assert_eq!(row[0].parse::<usize>().unwrap(), i);
            let values: Vec<f64> = row.iter().skip(1).map(|v| v.parse().unwrap()).collect();
            assert_eq!(values[..6], report.raw[i]);
            assert_eq!(values[6..], report.compensated[i]);
        }
    }
}
