//! `pegrl run`: one experiment.

use crate::cli::args::{RunArgs, StiffnessList};
use crate::cli::output::{results_written, say};
use crate::cli::paths;
use crate::cli::progress::episodes;
use pegrl::error::Result;
use pegrl::experiment::options::RunOptions;
use pegrl::report::stats::median;
use pegrl::store::layout::{TRACE, TRACE_FIGURE};

pub(crate) fn run(args: RunArgs) -> Result<()> {
    paths::output(args.output.out.as_deref())?;
    let opts = RunOptions {
        experiment: args.experiment,
        episodes: args.episodes.map(|e| e as usize),
        seed: args.seed,
        overlay: args.overlay.config,
        stiffness: args.stiffness.map(|StiffnessList(k)| k),
        out: args.output.out,
        replace: args.output.force,
        trace_episode: args.trace_episode.map(|k| k as usize),
    };
    let cfg = opts.config()?;
    let kind = opts.experiment;
    let (out, result) = episodes(cfg.run.episodes, kind.name(), |progress| opts.run(progress))?;
    results_written(&out);
    let n = result.episodes.len();
    let ok = result.successes();
    // Table 3's median (report::stats), so that a run says what its row will say.
    let steps: Vec<f64> = result.episodes.iter().map(|e| e.steps as f64).collect();
    say!(
        "{kind}: {n} episodes, success {ok}/{n} ({:.0} %), median adjustment steps {}, results in {}",
        100.0 * ok as f64 / n as f64,
        median(&steps),
        out.display()
    )?;
    match (opts.trace_episode, result.trace.last()) {
        (Some(k), Some(last)) => say!(
            "trace: episode {k}, {} adjustment steps, {} inner cycles over {:.2} s, in {} and {}",
            last.step,
            result.trace.len(),
            last.t_s,
            out.join(TRACE).display(),
            out.join(format!("{TRACE_FIGURE}.png")).display()
        ),
        _ => Ok(()),
    }
}
