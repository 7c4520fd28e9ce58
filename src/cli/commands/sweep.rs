//! `pegrl sweep`: every constant stiffness of a grid.

use crate::cli::args::{StiffnessList, SweepArgs};
use crate::cli::output::say;
use crate::cli::paths;
use crate::cli::progress::Progress;
use pegrl::error::{Error, Result};
use pegrl::experiment::sweep::{self, SweepOptions, SweepRow};

/// A constant's line: its stiffness and how it did.
fn line(what: &str, r: &SweepRow) -> String {
    format!(
        "{what}: K1 = {}, K2 = {}, K3 = {}: success {:.0} %, {:.1} steps, mean reward {:.3}",
        r.k1,
        r.k2,
        r.k3,
        100.0 * r.success_rate,
        r.mean_steps,
        r.mean_reward
    )
}

pub(crate) fn run(args: SweepArgs) -> Result<()> {
    paths::output(args.output.out.as_deref())?;
    let opts = SweepOptions {
        grid: args.grid.map(|StiffnessList(g)| g),
        episodes: args.episodes as usize,
        seed: args.seed,
        overlay: args.overlay.config,
        out: args.output.out,
        replace: args.output.force,
    };
    let (_, grid) = opts.resolve()?;
    let total = grid.len().pow(3);
    // An interrupted sweep of the same configuration resumes (and a finished one is kept
    // without --force): the bar counts only the constants left to run.
    let found = opts.finished_cells()?;
    let bar = Progress::new((total - found) as u64, "sweep");
    let started = std::time::Instant::now();
    let (out, run) = opts.run(&|| bar.inc())?;
    crate::cli::output::results_written(&out);
    bar.finish();
    let rows = &run.rows;
    let empty = || Error::Other("empty sweep".into());
    let best = sweep::best(rows).ok_or_else(empty)?;
    let uniform = sweep::best_uniform(rows).ok_or_else(empty)?;
    // The held-out scores as the folder holds them, read as Table 3 and check read them.
    let finished = sweep::read_finished(&out)?
        .ok_or_else(|| Error::Other(format!("{} has no DONE after its sweep", out.display())))?;
    let [held_best, held_uniform] = finished.held_out;
    let done = match (run.already_finished, run.resumed) {
        (true, _) => "already finished there, nothing run".to_string(),
        (false, 0) => format!("in {:.1} s", started.elapsed().as_secs_f64()),
        (false, n) => format!(
            "in {:.1} s, resumed: {n} constants finished before, {} run now",
            started.elapsed().as_secs_f64(),
            rows.len() - n
        ),
    };
    say!(
        "sweep: {} constants × {} episodes (seed {}) {done}, results in {}",
        rows.len(),
        opts.episodes,
        opts.seed,
        out.display()
    )?;
    say!("{}", line("best constant", best))?;
    say!("{}", line("best single stiffness", uniform))?;
    say!(
        "held out (seed {}, {} episodes; what Table 3 and check compare with):",
        pegrl::config::EVAL_SEED,
        pegrl::config::EVAL_EPISODES
    )?;
    say!("{}", line("  best constant", &held_best))?;
    say!("{}", line("  best single stiffness", &held_uniform))
}
