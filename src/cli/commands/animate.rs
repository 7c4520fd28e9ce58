//! `pegrl animate`: one episode as an animated GIF of the side view.

use crate::cli::args::{AnimateArgs, Size};
use crate::cli::output::say;
use crate::cli::paths;
use pegrl::error::Result;
use pegrl::experiment::animation::{AnimateOptions, AnimationSource};

pub(crate) fn run(args: AnimateArgs) -> Result<()> {
    paths::output(args.output.out.as_deref())?;
    let Size(width, height) = args.size;
    let opts = AnimateOptions {
        source: AnimationSource::parse(&args.source)?,
        episode: args.episode as usize,
        seed: args.seed,
        overlay: args.overlay.config,
        size: (width, height),
        delay_ms: args.delay_ms,
        frame: args.frame,
        out: args.output.out,
        replace: args.output.force,
    };
    let animation = opts.run()?;
    crate::cli::output::results_written(&animation.out);
    say!(
        "animate: episode {}, {} adjustment steps, outcome {}: {} frames in {}",
        opts.episode,
        animation.frames - 1,
        animation.outcome.as_str(),
        animation.frames,
        animation.out.display()
    )
}
