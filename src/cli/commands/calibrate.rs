//! `pegrl calibrate`: gravity compensation, paper Fig. 11.

use crate::cli::args::CalibrateArgs;
use crate::cli::output::say;
use crate::cli::paths;
use pegrl::error::Result;
use pegrl::experiment::calibration::CalibrateOptions;

pub(crate) fn run(args: CalibrateArgs) -> Result<()> {
    paths::output(args.output.out.as_deref())?;
    let opts = CalibrateOptions {
        seed: args.seed,
        overlay: args.overlay.config,
        out: args.output.out,
        replace: args.output.force,
    };
    let report = opts.run()?;
    crate::cli::output::results_written(&opts.out_dir());
    say!("{}", report.summary())?;
    say!("results in {}", opts.out_dir().display())
}
