//! `pegrl check`: the regression guard.

use crate::cli::args::CheckArgs;
use crate::cli::commands::reproduce::reproduce;
use crate::cli::output::say;
use crate::cli::paths;
use pegrl::config::kind::ExperimentKind;
use pegrl::error::Result;
use pegrl::report::check::reuse::{CheckOptions, Reuse};
use pegrl::store::layout::REPRODUCE_DIR;
use std::process::ExitCode;

pub(crate) fn run(args: CheckArgs) -> Result<ExitCode> {
    // With --reuse the folder is read as it is; without, it is filled.
    match (&args.dir, args.reuse) {
        (Some(dir), true) => paths::existing_folder(dir, paths::REPRODUCTION)?,
        (Some(dir), false) => paths::output_folder(dir, "--dir")?,
        (None, _) => {}
    }
    let opts = CheckOptions {
        expect: args.expect,
        dir: args.dir,
        seeds: args.seeds.map(|s| s as usize),
        reuse: args.reuse,
        overlay: args.overlay.config,
    };
    let plan = opts.plan()?;
    match &plan.reuse {
        Some(Reuse::Reused) => say!(
            "check: reusing {REPRODUCE_DIR}, a finished reproduction of the same configuration \
             and seeds 1 to {} (nothing is run)",
            plan.seeds
        )?,
        Some(Reuse::NotReused(why)) => say!(
            "check: not reusing {REPRODUCE_DIR} ({why}); reproducing into {}",
            plan.dir.display()
        )?,
        None => {}
    }
    if let Some(reproduction) = &plan.reproduce {
        reproduce(reproduction, plan.robustness)?;
    }
    let outcome = pegrl::workflow::check(&plan)?;
    let counts: Vec<String> = ExperimentKind::ALL
        .iter()
        .map(|k| format!("{k} {}", outcome.runs.get(k).copied().unwrap_or(0)))
        .collect();
    let asked = match outcome.short() {
        true => format!(" (the check asks for {} each)", outcome.seeds),
        false => String::new(),
    };
    say!("check: {}: finished runs per method: {}{asked}", plan.dir.display(), counts.join(", "))?;
    for line in &outcome.lines {
        say!("{line}")?;
    }
    let failed = outcome.lines.iter().filter(|l| !l.pass).count();
    say!("check: {} of {} bounds hold", outcome.lines.len() - failed, outcome.lines.len())?;
    Ok(if outcome.passed() { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
