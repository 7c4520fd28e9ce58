//! Table 3 as files: `table3.csv`, written by the one CSV writer of records
//! ([`crate::store::record::csv_bytes`]), and `table3.md`.

use crate::config::kind::ExperimentKind;
use crate::error::Result;
use crate::experiment::sweep::SweepRow;
use crate::io::write_atomic;
use crate::report::table3::Table3;
use crate::report::table3::paper::PaperRow;
use crate::report::table3::summary::{Estimate, OurRow};
use crate::store::layout::{TABLE3_CSV, TABLE3_MD};
use crate::store::record::csv_bytes;
use std::path::{Path, PathBuf};

/// A CSV number: shortest round-trip form, empty for NaN or none.
fn csv_num(x: Option<f64>) -> String {
    match x {
        Some(v) if !v.is_nan() => v.to_string(),
        _ => String::new(),
    }
}

/// Column names of `table3.csv`.
pub const TABLE3_CSV_HEADER: [&str; 34] = [
    "source",
    "method",
    "experiment",
    "clearance_mm",
    "seeds",
    "converged_seeds",
    "trivially_converged_seeds",
    "episodes_to_converge_median",
    "episodes_to_converge_q1",
    "episodes_to_converge_q3",
    "steps_after_convergence",
    "steps_after_convergence_lo",
    "steps_after_convergence_hi",
    "success_rate",
    "success_rate_lo",
    "success_rate_hi",
    "success_after_convergence",
    "success_after_convergence_lo",
    "success_after_convergence_hi",
    "reward_after_convergence",
    "reward_after_convergence_lo",
    "reward_after_convergence_hi",
    "policy_success",
    "policy_success_lo",
    "policy_success_hi",
    "policy_steps",
    "policy_steps_lo",
    "policy_steps_hi",
    "policy_reward",
    "policy_reward_lo",
    "policy_reward_hi",
    "evaluated_seeds",
    "note",
    "seed_list",
];

/// The mean and interval columns of an estimate.
fn estimate(e: &Estimate) -> [String; 3] {
    [csv_num(Some(e.mean)), csv_num(Some(e.lo)), csv_num(Some(e.hi))]
}

/// Our row of `row`'s experiment (`source` = `ours`).
fn our_row(r: &OurRow) -> Vec<String> {
    let mut row = vec![
        "ours".to_string(),
        r.method().to_string(),
        r.experiment.name().to_string(),
        csv_num(Some(r.clearance_mm)),
        r.seeds.to_string(),
        r.converged_seeds.to_string(),
        r.trivially_converged_seeds.to_string(),
        csv_num(Some(r.episodes_to_converge_median)),
        csv_num(Some(r.episodes_to_converge_q1)),
        csv_num(Some(r.episodes_to_converge_q3)),
    ];
    row.extend(estimate(&r.steps_after_convergence));
    row.extend(estimate(&r.success_rate));
    row.extend(estimate(&r.success_after_convergence));
    row.extend(estimate(&r.reward_after_convergence));
    row.extend(estimate(&r.policy_success));
    row.extend(estimate(&r.policy_steps));
    row.extend(estimate(&r.policy_reward));
    row.push(r.evaluated_seeds.to_string());
    row.push(if r.experiment.learns() { String::new() } else { "no learning".into() });
    let seeds: Vec<String> = r.seed_list.iter().map(u64::to_string).collect();
    row.push(seeds.join(" "));
    row
}

/// A best constant of the sweep named `name` (`source` = `sweep`), at the clearance of our
/// rows. `held` is its score on the held-out evaluation starts, the start poses of every
/// saved policy's `eval/`: it fills the `policy_*` columns, beside the saved policies', and
/// the training columns stay empty (a constant is not trained). `selected` is its score on
/// the selection starts it was chosen on, of `selection_seed`, named in the note.
fn sweep_row(
    name: &str,
    held: &SweepRow,
    selected: &SweepRow,
    selection_seed: Option<u64>,
    clearance_mm: f64,
) -> Vec<String> {
    let mut row = vec!["sweep".to_string(), name.to_string(), "constant".to_string()];
    row.push(csv_num(Some(clearance_mm)));
    // seeds … reward_after_convergence_hi: training figures, which a constant has none of.
    row.extend(std::iter::repeat_n(String::new(), 18));
    let one = |x: f64| [csv_num(Some(x)), String::new(), String::new()];
    row.extend(one(held.success_rate));
    row.extend(one(held.mean_steps));
    row.extend(one(held.mean_reward));
    row.push(String::new());
    let seed = selection_seed.map_or("unknown".to_string(), |s| s.to_string());
    row.push(format!(
        "constant [{}; {}; {}] chosen on the selection starts (seed {seed}; {} episodes; mean \
         reward {}, success {}), policy_* columns on the held-out evaluation starts ({} \
         episodes)",
        held.k1,
        held.k2,
        held.k3,
        selected.episodes,
        selected.mean_reward,
        selected.success_rate,
        held.episodes
    ));
    row.push(String::new());
    row
}

/// A row of the paper (`paper`, or `reference` for the methods we do not run).
fn paper_row(p: &PaperRow) -> Vec<String> {
    let range = |r: Option<(f64, f64)>| match r {
        Some((a, b)) if a == b => [csv_num(Some(a)), csv_num(Some(a)), csv_num(Some(a))],
        Some((a, b)) => [String::new(), csv_num(Some(a)), csv_num(Some(b))],
        None => Default::default(),
    };
    let mut row = vec![
        if p.experiment.is_some() { "paper" } else { "reference" }.to_string(),
        p.method.to_string(),
        p.experiment.map(|k| k.name().to_string()).unwrap_or_default(),
        csv_num(Some(p.clearance_mm)),
        String::new(),
        String::new(),
        String::new(),
        csv_num(p.episodes_to_converge),
        String::new(),
        String::new(),
    ];
    row.extend(range(p.steps));
    if p.experiment == Some(ExperimentKind::Fuzzy) {
        row.extend(range(p.success));
        row.extend(range(None));
    } else {
        row.extend(range(None));
        row.extend(range(p.success));
    }
    row.extend([csv_num(p.reward), String::new(), String::new()]);
    // policy_success, policy_steps, policy_reward: the paper evaluates no saved policy apart.
    row.extend(std::iter::repeat_n(String::new(), 9));
    row.push(String::new());
    row.push(p.note.to_string());
    row.push(String::new());
    row
}

impl Table3 {
    /// The table as CSV, columns [`TABLE3_CSV_HEADER`]: our rows (`source` = `ours`), the
    /// sweep's two best constants (`sweep`: their held-out scores in the `policy_*` columns,
    /// no training columns), then the paper's (`paper`, or `reference` for \[13\] and
    /// \[15\]). Numbers in Rust's shortest round-trip form, `inf` for an infinite episode
    /// count, empty where there is none; for the paper's rows the `_lo`/`_hi` columns hold a
    /// reported range, not an interval.
    pub fn to_csv(&self) -> String {
        let mut rows: Vec<Vec<String>> = self.ours.iter().map(our_row).collect();
        if let Some(b) = &self.baseline {
            let clearance = self.ours.first().map_or(f64::NAN, |o| o.clearance_mm);
            let [selected, selected_uniform] = &b.selected;
            rows.push(sweep_row(
                "Best constant admittance (ours, chosen out of sample)",
                &b.best,
                selected,
                b.seed(),
                clearance,
            ));
            rows.push(sweep_row(
                "Best single-stiffness constant (ours, chosen out of sample)",
                &b.best_uniform,
                selected_uniform,
                b.seed(),
                clearance,
            ));
        }
        rows.extend(self.paper.iter().map(paper_row));
        let bytes = csv_bytes(Path::new(TABLE3_CSV), &TABLE3_CSV_HEADER, &rows)
            .expect("rows of strings always serialise");
        String::from_utf8(bytes).expect("the CSV is built from UTF-8 strings")
    }

    /// Write `table3.md` and `table3.csv` into `dir`, atomically. Returns their paths.
    pub fn write(&self, dir: &Path) -> Result<(PathBuf, PathBuf)> {
        let md = dir.join(TABLE3_MD);
        let csv = dir.join(TABLE3_CSV);
        write_atomic(&md, self.markdown().as_bytes())?;
        write_atomic(&csv, self.to_csv().as_bytes())?;
        Ok((md, csv))
    }
}
