//! Table 3 as text: the Markdown of `table3.md` with its notes, and the compact table
//! for a terminal.

use crate::config::kind::ExperimentKind;
use crate::config::{EVAL_EPISODES, EVAL_SEED};
use crate::experiment::sweep::SweepRow;
use crate::report::stats::TABLE_RESAMPLES;
use crate::report::table3::Table3;
use crate::report::table3::paper::PaperRow;
use crate::report::table3::summary::{Estimate, OurRow};
use std::fmt::Write as _;

/// `text` broken into lines of at most `width` characters, at spaces (a longer word keeps
/// its own line).
fn wrap(text: &str, width: usize) -> String {
    let mut out = String::new();
    let mut line = 0;
    for word in text.split_whitespace() {
        let n = word.chars().count();
        if line > 0 && line + 1 + n > width {
            out.push('\n');
            line = 0;
        }
        if line > 0 {
            out.push(' ');
            line += 1;
        }
        out.push_str(word);
        line += n;
    }
    out.push('\n');
    out
}

/// A number for a table cell: `decimals` decimals, `–` for NaN, `∞` for infinity.
pub(crate) fn cell(x: f64, decimals: usize) -> String {
    if x.is_nan() {
        "–".into()
    } else if x.is_infinite() {
        if x > 0.0 { "∞".into() } else { "−∞".into() }
    } else {
        let s = format!("{x:.decimals$}");
        // Typographic minus, and no "−0.0".
        if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
            s[1..].to_string()
        } else {
            s.replacen('-', "−", 1)
        }
    }
}

/// Our saved-policy success cell: `mean [lo, hi]`, with `(n/N)` when only n of the N seeds
/// have an evaluation.
fn policy_cell(row: &OurRow) -> String {
    let cell = estimate_cell(&row.policy_success, 1, 100.0, " %");
    if row.evaluated_seeds > 0 && row.evaluated_seeds < row.seeds {
        format!("{cell} ({}/{})", row.evaluated_seeds, row.seeds)
    } else {
        cell
    }
}

/// `mean [lo, hi]`.
fn estimate_cell(e: &Estimate, decimals: usize, scale: f64, unit: &str) -> String {
    if e.mean.is_nan() {
        return "–".into();
    }
    let m = cell(e.mean * scale, decimals);
    if e.lo.is_nan() || e.hi.is_nan() {
        return format!("{m}{unit}");
    }
    format!("{m}{unit} [{}, {}]", cell(e.lo * scale, decimals), cell(e.hi * scale, decimals))
}

/// A paper range: `a` or `a–b`.
fn range_cell(r: Option<(f64, f64)>, decimals: usize, scale: f64, unit: &str) -> String {
    match r {
        None => "–".into(),
        Some((a, b)) if a == b => format!("{}{unit}", cell(a * scale, decimals)),
        Some((a, b)) => {
            format!("{}–{}{unit}", cell(a * scale, decimals), cell(b * scale, decimals))
        }
    }
}

/// Column headers of the Markdown table. The statistic over seeds is named in the notes
/// and, for the columns a check bound reads too, in the header.
const MARKDOWN_HEADER: [&str; 8] = [
    "Method",
    "Clearance (mm)",
    "Episodes to converge, median [IQR] (seeds converged)",
    "Adjustment steps after convergence, mean",
    "Success rate, all episodes",
    "Success rate after convergence",
    "Cumulative reward after convergence",
    "Saved policy success (eval)",
];

/// The same columns, short, for a terminal.
const COMPACT_HEADER: [&str; 8] = [
    "Method",
    "Clear. (mm)",
    "Episodes to converge (median)",
    "Steps after conv. (mean)",
    "Success, all",
    "Success after conv.",
    "Reward after conv.",
    "Saved policy success",
];

/// Column headers of the honest-baseline table.
const BASELINE_HEADER: [&str; 6] =
    ["Method", "Stiffness", "Success", "Mean steps", "Mean reward", "Reward minus best constant"];

impl Table3 {
    /// The honest-baseline section's introduction (Markdown) and rows: each saved policy
    /// beside the best constant stiffness on the same held-out starts.
    fn baseline_rows(&self) -> Option<(String, Vec<Vec<String>>)> {
        let b = self.baseline.as_ref()?;
        let k = |r: &SweepRow| format!("[{}, {}, {}]", r.k1, r.k2, r.k3);
        let [sel_best, sel_uniform] = &b.selected;
        let intro = format!(
            "The saved policies run greedily (`eval/`: {EVAL_EPISODES} episodes, seed {}). \
             The constants are chosen out of sample: `pegrl sweep` runs {} constants \
             [K1 (x, y), K2 (z), K3 (rotation)] over the grid {:?} for {} episodes each on the \
             selection starts (seed {}), where the best of the grid scored {:.2} ({:.0} %) and \
             the best single stiffness {:.2} ({:.0} %); both are then scored below on the \
             evaluation starts, the same start poses as every saved policy's. SARSA is \
             compared with the best constant it could choose itself (one stiffness on every \
             axis), DDPG with the best of the whole grid.",
            EVAL_SEED,
            b.constants,
            b.grid,
            b.episodes,
            b.seed().map_or("unknown".to_string(), |s| s.to_string()),
            sel_best.mean_reward,
            100.0 * sel_best.success_rate,
            sel_uniform.mean_reward,
            100.0 * sel_uniform.success_rate,
        );
        let mut rows = Vec::new();
        for (name, r) in [
            ("Best constant admittance (ours, chosen out of sample)", &b.best),
            ("Best single-stiffness constant (ours, chosen out of sample)", &b.best_uniform),
        ] {
            rows.push(vec![
                name.to_string(),
                k(r),
                format!("{} %", cell(100.0 * r.success_rate, 0)),
                cell(r.mean_steps, 1),
                cell(r.mean_reward, 2),
                "–".to_string(),
            ]);
        }
        for row in self.ours.iter().filter(|r| r.evaluated_seeds > 0) {
            if !matches!(row.experiment, ExperimentKind::Sarsa | ExperimentKind::Ddpg) {
                continue;
            }
            let reference = b.for_experiment(row.experiment);
            let margin = row.policy_reward.mean - reference.mean_reward;
            rows.push(vec![
                format!("{} saved policy ({} seeds)", row.method(), row.evaluated_seeds),
                "learned".to_string(),
                estimate_cell(&row.policy_success, 0, 100.0, " %"),
                estimate_cell(&row.policy_steps, 1, 1.0, ""),
                estimate_cell(&row.policy_reward, 2, 1.0, ""),
                format!("{} vs {}", cell(margin, 2), k(reference)),
            ]);
        }
        Some((intro, rows))
    }

    /// The honest-baseline section of the Markdown.
    fn baseline_markdown(&self, out: &mut String) {
        let Some((intro, rows)) = self.baseline_rows() else { return };
        let _ =
            writeln!(out, "\n### Saved policies against the best constant stiffness\n\n{intro}\n");
        let _ = writeln!(out, "| {} |", BASELINE_HEADER.join(" | "));
        out.push_str("|---|---|---|---|---|---|\n");
        for row in rows {
            let _ = writeln!(out, "| {} |", row.join(" | "));
        }
    }

    /// The cells of the main table, row by row: each of our rows followed by the paper's
    /// row for the same method, the two reference methods last.
    fn rows(&self) -> Vec<Vec<String>> {
        let paper_row = |p: &PaperRow| {
            let steps = range_cell(p.steps, 0, 1.0, "");
            let success = range_cell(p.success, 0, 100.0, " %");
            // The paper's success figures are those of the converged (or fixed) controller.
            let (all, after) = match p.experiment {
                Some(ExperimentKind::Fuzzy) => (success, "–".to_string()),
                Some(ExperimentKind::Position) => ("very low".to_string(), "–".to_string()),
                _ => ("–".to_string(), success),
            };
            let episodes = match (p.experiment, p.episodes_to_converge) {
                (_, Some(e)) => cell(e, 0),
                (Some(ExperimentKind::Position), None) => "no convergence".into(),
                (Some(ExperimentKind::Fuzzy), None) => "(no learning)".into(),
                _ => "–".into(),
            };
            let reward = match (p.experiment, p.reward) {
                (_, Some(r)) => format!("≈ {}", cell(r, 1)),
                (Some(ExperimentKind::Position), None) => "oscillating".into(),
                _ => "–".into(),
            };
            vec![
                p.method.to_string(),
                cell(p.clearance_mm, 1),
                episodes,
                steps,
                all,
                after,
                reward,
                "–".to_string(),
            ]
        };
        let mut rows = Vec::new();
        for row in &self.ours {
            let episodes = if !row.experiment.learns() {
                "(no learning)".to_string()
            } else if row.episodes_to_converge_median.is_infinite() {
                format!("not converged ({}/{})", row.converged_seeds, row.seeds)
            } else {
                format!(
                    "{} [{}–{}] ({}/{})",
                    cell(row.episodes_to_converge_median, 1),
                    cell(row.episodes_to_converge_q1, 1),
                    cell(row.episodes_to_converge_q3, 1),
                    row.converged_seeds,
                    row.seeds
                )
            };
            rows.push(vec![
                row.method().to_string(),
                cell(row.clearance_mm, 1),
                episodes,
                estimate_cell(&row.steps_after_convergence, 1, 1.0, ""),
                estimate_cell(&row.success_rate, 0, 100.0, " %"),
                estimate_cell(&row.success_after_convergence, 0, 100.0, " %"),
                estimate_cell(&row.reward_after_convergence, 2, 1.0, ""),
                policy_cell(row),
            ]);
            for p in self.paper.iter().filter(|p| p.experiment == Some(row.experiment)) {
                rows.push(paper_row(p));
            }
        }
        for p in &self.paper {
            let shown = p.experiment.is_some_and(|k| self.ours.iter().any(|r| r.experiment == k));
            if !shown {
                rows.push(paper_row(p));
            }
        }
        rows
    }

    /// The seed count line: `Seeds: 10 per method.` or each method's count.
    fn seeds_line(&self) -> String {
        let counts: Vec<usize> = self.ours.iter().map(|r| r.seeds).collect();
        if !counts.is_empty() && counts.iter().all(|&c| c == counts[0]) {
            format!("Seeds: {} per method.", counts[0])
        } else {
            let seeds: Vec<String> =
                self.ours.iter().map(|r| format!("{} {}", r.experiment, r.seeds)).collect();
            format!("Seeds: {}.", seeds.join(", "))
        }
    }

    /// The table for a terminal `width` columns wide: the same cells as [`Table3::markdown`]
    /// with short headers, wrapped to fit, and two lines of notes instead of five
    /// paragraphs (those are in `table3.md`).
    pub fn compact(&self, width: u16) -> String {
        let table = |header: &[&str], rows: Vec<Vec<String>>| {
            let mut t = comfy_table::Table::new();
            t.load_style(comfy_table::presets::UTF8_FULL_CONDENSED)
                .set_content_arrangement(comfy_table::ContentArrangement::Dynamic)
                .set_width(width)
                .set_header(header.to_vec());
            for row in rows {
                t.add_row(row);
            }
            t.trim_fmt()
        };
        let mut out = table(&COMPACT_HEADER, self.rows());
        out.push('\n');
        if let Some((_, rows)) = self.baseline_rows() {
            out.push_str("\nSaved policies against the best constant stiffness, on the same held-out starts:\n");
            out.push_str(&table(&BASELINE_HEADER, rows));
            out.push('\n');
        }
        let notes = format!(
            "Ours: mean over seeds [95 % bootstrap interval]; episodes to converge: median \
             [IQR] over seeds (seeds converged); steps and reward after convergence: the last \
             {} episodes. {}",
            self.rule.window,
            self.seeds_line()
        );
        out.push('\n');
        out.push_str(&wrap(&notes, width.into()));
        out
    }

    /// The table as Markdown: each of our rows followed by the paper's row for the same
    /// method, the two reference methods last, then the notes, the convergence definition
    /// and the seed count.
    pub fn markdown(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(out, "| {} |", MARKDOWN_HEADER.join(" | "));
        out.push_str("|---|---|---|---|---|---|---|---|\n");
        for row in self.rows() {
            let _ = writeln!(out, "| {} |", row.join(" | "));
        }
        self.baseline_markdown(&mut out);
        let w = self.rule.window;
        out.push('\n');
        let _ = writeln!(
            out,
            "Ours: mean over seeds with its 95 % percentile bootstrap interval in brackets \
             ({TABLE_RESAMPLES} resamples). Episodes to converge: median over seeds with the \
             interquartile range, a seed that never converged counting as ∞; in parentheses the \
             seeds that converged. Adjustment steps and cumulative reward after convergence: the \
             mean of the last {w} episodes of every seed, converged or not. Success rate after \
             convergence: the episodes from the converged episode on, over the converged seeds. \
             Saved policy success: each run's saved policy run greedily, without exploration or \
             learning, for {EVAL_EPISODES} episodes from other start poses than its training's \
             (`pegrl eval`, the run's `eval/` folder), over the seeds that have one (their count \
             in parentheses when some have none)."
        );
        let trivial: usize = self.ours.iter().map(|r| r.trivially_converged_seeds).sum();
        let _ = writeln!(
            out,
            "\nA run that meets the rule only at k = n − {} (its last {w} episodes, where the \
             only window is the reference itself) counts as not converged{}.",
            w - 1,
            if trivial > 0 {
                format!(" ({trivial} run{} here)", if trivial == 1 { "" } else { "s" })
            } else {
                String::new()
            }
        );
        let _ = writeln!(
            out,
            "\nPaper: Table 3 and §3.2–3.5; rewards read off Figs 8, 9 and 12. The paper's \
             success rates are those of the converged (or fixed) controller."
        );
        let _ = writeln!(out, "\n{}", self.rule.describe());
        let _ = writeln!(out, "\n{}", self.seeds_line());
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_format() {
        assert_eq!(cell(-2.75, 1), "−2.8");
        assert_eq!(cell(-0.01, 1), "0.0");
        assert_eq!(cell(f64::INFINITY, 0), "∞");
        assert_eq!(cell(f64::NAN, 0), "–");
        assert_eq!(range_cell(Some((0.79, 0.94)), 0, 100.0, " %"), "79–94 %");
    }
}
