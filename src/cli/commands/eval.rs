//! `pegrl eval`: a saved policy run greedily.

use crate::cli::args::EvalArgs;
use crate::cli::output::{results_written, say};
use crate::cli::paths;
use crate::cli::progress::episodes;
use pegrl::error::Result;
use pegrl::experiment::options::EvalOptions;

pub(crate) fn run(args: EvalArgs) -> Result<()> {
    paths::output(args.output.out.as_deref())?;
    let opts = EvalOptions {
        policy: args.policy,
        episodes: args.episodes.episodes as usize,
        seed: args.seed,
        overlay: args.overlay.config,
        tilt_deg: args.tilt_deg.map(Into::into),
        offset_mm: args.offset_mm.map(Into::into),
        out: args.output.out,
        replace: args.output.force,
    };
    let evaluation = opts.resolve()?;
    let result = episodes(evaluation.config.run.episodes, "eval", |progress| {
        evaluation.run(opts.replace, progress)
    })?;
    results_written(&evaluation.out);
    let n = result.episodes.len();
    let ok = result.successes();
    say!(
        "eval: success {ok}/{n} ({:.1} %), results in {}",
        100.0 * ok as f64 / n as f64,
        evaluation.out.display()
    )
}
