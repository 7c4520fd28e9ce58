//! `pegrl config`: the resolved configuration on stdout.

use crate::cli::args::ConfigArgs;
use crate::cli::output::say_raw;
use pegrl::error::Result;
use pegrl::experiment::config_file;

pub(crate) fn run(args: ConfigArgs) -> Result<()> {
    let cfg = config_file::resolve(args.experiment, args.overlay.config.as_deref())?;
    if args.reference {
        say_raw!("{}", config_file::reference_text(&cfg))
    } else {
        say_raw!("{}", cfg.to_toml())
    }
}
