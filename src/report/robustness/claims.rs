//! The paper's robustness claims judged against the robustness table, by one rule
//! ([`VERDICT_RULE`]), and the table with its verdicts as Markdown (`robustness.md`).

use crate::experiment::robustness::{CONDITIONS, Condition, Factor, Method};
use crate::report::robustness::{RobustnessRow, find};
use std::fmt::Write as _;

/// How much more of its training success than the best constant a method may lose before
/// the loss counts against it: 0.10, about 1.5 standard errors of the difference of two
/// such shares at this table's sizes (10 × 100 episodes against 100 near 50–90 %).
pub const MARGIN: f64 = 0.10;

/// The verdict rule, as `robustness.md` states it.
pub const VERDICT_RULE: &str = "A method's loss on a factor is the share of its training \
    success rate that it loses at its worst level outside the training distribution (the \
    tilt and offset levels not marked (T)): (training − worst) / training, so that a method \
    that succeeds less often to begin with cannot look robust by having less to lose. \
    SARSA's and DDPG's robustness claim holds when, on both tilt and offset, the loss \
    exceeds the best constant's loss by at most 0.10. The fuzzy claim (its effect \
    decreased) holds when, on tilt or offset, its loss exceeds 0.10 and the best constant's \
    loss by more than 0.10. A method without training successes cannot be judged, nor one \
    measured on fewer than 3 learner seeds or fewer than 50 episodes per evaluation (its own \
    or the best constant's): below that a difference of 0.10 is within the noise.";

/// The fewest seeds of a learner whose claim is judged ([`VERDICT_RULE`]).
pub const MIN_VERDICT_SEEDS: usize = 3;

/// The fewest episodes per evaluation of a method, or of the best constant, whose claim is
/// judged ([`VERDICT_RULE`]).
pub const MIN_VERDICT_EPISODES: usize = 50;

/// A method's drop on a factor: (success at training − lowest success over the factor's
/// levels outside the training distribution, the level of that lowest success).
pub fn drop_on(rows: &[RobustnessRow], method: &str, factor: Factor) -> Option<(f64, String)> {
    let training = find(rows, method, "training")?.success_rate;
    let shifted = |r: &&RobustnessRow| r.factor == factor.name() && !r.is_training();
    let worst = rows
        .iter()
        .filter(|r| r.method == method)
        .filter(shifted)
        .min_by(|a, b| a.success_rate.total_cmp(&b.success_rate))?;
    Some((training - worst.success_rate, worst.level.clone()))
}

/// One claim of the paper with its measured verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    /// The method the claim is about.
    pub method: Method,
    /// The claim, quoted, with its section.
    pub claim: &'static str,
    /// `holds`, `does not hold`, or why it cannot be judged.
    pub verdict: String,
    /// The numbers behind the verdict.
    pub measured: String,
}

/// A change of a rate in percentage points, signed: `-31`, `+6`, `0`.
fn signed(x: f64) -> String {
    let v = (100.0 * x).round();
    if v == 0.0 { "0".to_string() } else { format!("{v:+}") }
}

/// The paper's robustness claims, with the section they are made in.
const CLAIMS: [(Method, &str); 3] = [
    (
        Method::Fuzzy,
        "§3.3: the fuzzy controller's \"assembly effect … decreased when we slightly \
         changed the initial position and angle of the peg\"",
    ),
    (
        Method::Sarsa,
        "§3.4: SARSA has \"robustness against changes in the initial position and angle\"",
    ),
    (
        Method::Ddpg,
        "§3.5: DDPG has \"robustness against changes in the initial position and angle\"",
    ),
];

/// What a method loses on tilt and offset against the best constant: one line per factor,
/// and per factor (the method's loss, its excess over the constant's); `None` when a factor
/// cannot be compared.
fn losses(rows: &[RobustnessRow], method: Method) -> (Vec<String>, Option<Vec<(f64, f64)>>) {
    let mut measured = Vec::new();
    let mut excess = Vec::new();
    let mut judged = true;
    let share = |drop: f64, m: &str| {
        let t = find(rows, m, "training").map_or(0.0, |r| r.success_rate);
        if t > 0.0 { drop / t } else { f64::NAN }
    };
    for factor in [Factor::Tilt, Factor::Offset] {
        let own = drop_on(rows, method.name(), factor);
        let constant = drop_on(rows, "constant", factor);
        let (Some((d, at)), Some((dc, atc))) = (own, constant) else {
            judged = false;
            continue;
        };
        let (l, lc) = (share(d, method.name()), share(dc, "constant"));
        measured.push(format!(
            "{}: {} points at {at}, loss {l:.2}; best constant {} points at {atc}, loss {lc:.2}",
            factor.name(),
            signed(-d),
            signed(-dc)
        ));
        judged &= !(l.is_nan() || lc.is_nan());
        excess.push((l, l - lc));
    }
    (measured, judged.then_some(excess))
}

/// The verdict on `method`'s claim by [`VERDICT_RULE`], from its `excess` losses.
fn verdict(rows: &[RobustnessRow], method: Method, excess: Option<&[(f64, f64)]>) -> String {
    let small = [method.name(), "constant"].into_iter().find_map(|m| {
        let r = find(rows, m, "training")?;
        let per = r.episodes / r.seeds.max(1);
        let learner = matches!(m, "sarsa" | "ddpg");
        let too_few = per < MIN_VERDICT_EPISODES || (learner && r.seeds < MIN_VERDICT_SEEDS);
        too_few.then(|| format!("{m} {} × {per}", r.seeds))
    });
    if let Some(small) = small {
        return format!(
            "cannot be judged ({small} evaluations × episodes; the rule needs at least \
             {MIN_VERDICT_SEEDS} learner seeds and {MIN_VERDICT_EPISODES} episodes per \
             evaluation)"
        );
    }
    let Some(excess) = excess else {
        return "cannot be judged (the method or the sweep's best constant is missing, or has \
                no training success)"
            .to_string();
    };
    let holds = match method {
        Method::Fuzzy => excess.iter().any(|&(d, x)| d > MARGIN && x > MARGIN),
        _ => excess.iter().all(|&(_, x)| x <= MARGIN),
    };
    if holds { "holds" } else { "does not hold" }.to_string()
}

/// The paper's robustness claims judged by [`VERDICT_RULE`] on `rows`.
pub fn claims(rows: &[RobustnessRow]) -> Vec<Claim> {
    CLAIMS
        .into_iter()
        .map(|(method, claim)| {
            let (measured, excess) = losses(rows, method);
            let verdict = verdict(rows, method, excess.as_deref());
            let training = find(rows, method.name(), "training")
                .map(|r| format!("training success {:.0} %; ", 100.0 * r.success_rate))
                .unwrap_or_default();
            Claim { method, claim, verdict, measured: format!("{training}{}", measured.join("; ")) }
        })
        .collect()
}

/// A method's column header.
pub(crate) fn method_label(method: &str, constant: Option<[f64; 3]>) -> String {
    match (method, constant) {
        ("constant", Some([a, b, c])) => format!("best constant ({a}, {b}, {c})"),
        ("constant", None) => "best constant".to_string(),
        (m, _) => m.to_string(),
    }
}

/// The Markdown of the table and the claims.
pub fn markdown(rows: &[RobustnessRow], constant: Option<[f64; 3]>, missing: &[String]) -> String {
    let methods: Vec<&str> = Method::ALL
        .iter()
        .map(|m| m.name())
        .filter(|m| rows.iter().any(|r| r.method == *m))
        .collect();
    let mut out = String::from("# Robustness: every method under shifted starts and physics\n\n");
    out.push_str(
        "Success rate [95 % bootstrap interval] and mean cumulative reward of each method's \
         greedy evaluation, on the same held-out start poses for every method at a level. One \
         factor is shifted at a time; (T) marks a level inside the training distribution.\n\n",
    );
    table(&mut out, rows, &methods, constant);
    let _ = writeln!(out, "\n{}", sizes(rows, &methods));
    for m in missing {
        let _ = writeln!(out, "\nLeft out: {m}.");
    }
    out.push_str("\n## The paper's claims\n\n");
    let _ = writeln!(out, "Rule: {VERDICT_RULE}\n");
    out.push_str("| Method | Claim | Verdict | Measured |\n|---|---|---|---|\n");
    for c in claims(rows) {
        let _ = writeln!(
            out,
            "| {} | {} | **{}** | {} |",
            c.method.name(),
            c.claim,
            c.verdict,
            c.measured
        );
    }
    out
}

/// Whether the condition of `key` is inside the training distribution, as `rows` mark it
/// (the defaults' mark when no row is at it).
fn is_training(rows: &[RobustnessRow], condition: &Condition) -> bool {
    let key = condition.key();
    let mut at = rows.iter().filter(|r| r.key() == key);
    match at.next() {
        Some(first) => first.is_training() && at.all(RobustnessRow::is_training),
        None => condition.training,
    }
}

/// The table of `robustness.md`: one row per condition, one column per method.
fn table(out: &mut String, rows: &[RobustnessRow], methods: &[&str], constant: Option<[f64; 3]>) {
    let _ = write!(out, "| Factor | Level |");
    for m in methods {
        let _ = write!(out, " {} |", method_label(m, constant));
    }
    out.push_str("\n|---|---|");
    out.push_str(&"---|".repeat(methods.len()));
    out.push('\n');
    for condition in &CONDITIONS {
        let key = condition.key();
        let training = is_training(rows, condition);
        let mark = if training && condition.factor != Factor::Training { " (T)" } else { "" };
        let _ = write!(out, "| {} | {}{mark} |", condition.factor.describe(), condition.level);
        for m in methods {
            match find(rows, m, &key) {
                Some(r) => {
                    let _ = write!(
                        out,
                        " {:.0} % [{:.0}–{:.0}], {:.2} |",
                        100.0 * r.success_rate,
                        100.0 * r.success_ci_lo,
                        100.0 * r.success_ci_hi,
                        r.mean_reward
                    );
                }
                None => out.push_str(" – |"),
            }
        }
        out.push('\n');
    }
}

/// The line under the table: each method's evaluations × episodes, and what its intervals
/// resample.
fn sizes(rows: &[RobustnessRow], methods: &[&str]) -> String {
    let seeds: Vec<String> = methods
        .iter()
        .filter_map(|m| {
            find(rows, m, "training")
                .map(|r| format!("{m} {} × {}", r.seeds, r.episodes / r.seeds.max(1)))
        })
        .collect();
    // What each interval resamples, as `rows` chose it: one evaluation has only episodes.
    let over = |what: &str| -> Vec<&str> {
        methods
            .iter()
            .copied()
            .filter(|m| find(rows, m, "training").is_some_and(|r| r.ci_over == what))
            .collect()
    };
    let mut intervals = Vec::new();
    for (what, text) in
        [("seeds", "over the seeds"), ("episodes", "over the episodes of one evaluation")]
    {
        let ms = over(what);
        if !ms.is_empty() {
            intervals.push(format!("{text} for {}", ms.join(", ")));
        }
    }
    format!("Evaluations × episodes: {}. Intervals: {}.", seeds.join(", "), intervals.join("; "))
}
