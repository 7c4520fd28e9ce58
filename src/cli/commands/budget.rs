//! `pegrl budget`: the learners at several budgets beside the best constant.

use crate::cli::args::BudgetArgs;
use crate::cli::output::say;
use crate::cli::paths;
use crate::cli::progress::Stages;
use pegrl::error::Result;
use pegrl::workflow::budget::{self, BudgetOptions};

pub(crate) fn run(args: BudgetArgs) -> Result<()> {
    // A missing baseline is the library's to refuse: its message says how to make one.
    if args.baseline.exists() {
        paths::existing_folder(&args.baseline, paths::REPRODUCTION)?;
    }
    paths::output_folder(&args.out, "--out")?;
    let opts = BudgetOptions {
        seeds: args.seeds as usize,
        multiples: args.multiples,
        out: args.out,
        baseline: args.baseline,
        overlay: args.overlay.config,
    };
    let stages = Stages::new();
    let started = std::time::Instant::now();
    let outcome = budget::budget(&opts, &stages);
    stages.finish();
    let outcome = outcome?;
    crate::cli::output::results_written(&opts.out);
    say!("{}", outcome.markdown.trim_end())?;
    say!(
        "\nbudget: {} saved policies in {:.1} s, results in {}",
        outcome.rows.len(),
        started.elapsed().as_secs_f64(),
        opts.out.display()
    )
}
