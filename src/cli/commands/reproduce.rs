//! `pegrl reproduce`: every experiment over seeds, the sweep, the figures, Table 3 and the
//! robustness table.

use crate::cli::args::{ReproduceArgs, StiffnessList};
use crate::cli::commands::compare::show_table;
use crate::cli::output::{say, tell};
use crate::cli::paths;
use crate::cli::progress::Stages;
use pegrl::error::Result;
use pegrl::experiment::reproduce::ReproduceOptions;
use pegrl::workflow::{self, ReproduceOutcome, RobustnessOutcome};
use std::path::Path;

/// The options of `args`.
pub(crate) fn options(args: &ReproduceArgs) -> ReproduceOptions {
    let mut opts = ReproduceOptions::new(args.out.clone());
    opts.overlay = args.overlay.config.clone();
    opts.seeds = args.seeds as usize;
    opts.episodes = args.episodes.map(|e| e as usize);
    opts.shard = args.shard;
    opts.sweep_grid = match (args.no_sweep, &args.sweep_grid) {
        (true, _) => Some(Vec::new()),
        (false, Some(StiffnessList(g))) => Some(g.clone()),
        (false, None) => None,
    };
    opts
}

pub(crate) fn run(args: ReproduceArgs) -> Result<()> {
    paths::output_folder(&args.out, "--out")?;
    let opts = options(&args);
    reproduce(&opts, !args.no_robustness)
}

/// Run the reproduction `opts` (and its robustness table when `with_robustness`) and print
/// what it did: what `reproduce` and a `check` that reproduces print alike.
pub(crate) fn reproduce(opts: &ReproduceOptions, with_robustness: bool) -> Result<()> {
    let stages = Stages::new();
    let outcome = workflow::reproduce(opts, with_robustness, &stages);
    stages.finish();
    let outcome = outcome?;
    crate::cli::output::results_written(&opts.out);
    for (dir, why) in &outcome.summary.damaged {
        tell!("warning: {} failed its manifest and was run again: {why}", dir.display());
    }
    say!("{}", summary_line(&outcome, &opts.out))?;
    if let Some(r) = &outcome.robustness {
        say!("{}", robustness_lines(r))?;
    }
    match &outcome.aggregate {
        Some(aggregate) => {
            say!("")?;
            show_table(&aggregate.table, &opts.out)
        }
        None => say!(
            "shard done: run `pegrl merge {}` once every shard has finished",
            opts.out.display()
        ),
    }
}

/// `reproduce: N runs (…) in T s, results in DIR`.
fn summary_line(outcome: &ReproduceOutcome, out: &Path) -> String {
    let s = &outcome.summary;
    let evaluated = match s.evaluated {
        0 => String::new(),
        n => format!(", {n} of them with their saved policy evaluated again"),
    };
    let swept = match (s.swept, s.sharded) {
        (false, _) => "",
        (true, false) => ", and the constant-stiffness sweep",
        (true, true) => ", and its part of the constant-stiffness sweep",
    };
    format!(
        "reproduce: {} runs ({} run now, {} already finished{evaluated}){swept} in {:.1} s, results in {}",
        s.jobs,
        s.ran,
        s.skipped,
        outcome.elapsed.as_secs_f64(),
        out.display()
    )
}

/// The robustness table's summary, its verdicts and what it left out.
pub(crate) fn robustness_lines(r: &RobustnessOutcome) -> String {
    let episodes = r.run.evaluations.first().map_or(0, |e| e.episodes.len());
    let mut text = format!(
        "robustness: {} evaluations ({} run now) × {episodes} episodes in {:.1} s, table in {}",
        r.run.evaluations.len(),
        r.run.ran,
        r.elapsed.as_secs_f64(),
        r.files.md.display()
    );
    for claim in pegrl::report::robustness::claims(&r.files.rows) {
        text.push_str(&format!("\n  {} claim: {}", claim.method.name(), claim.verdict));
    }
    for m in &r.run.missing {
        text.push_str(&format!("\n  left out: {m}"));
    }
    text
}
