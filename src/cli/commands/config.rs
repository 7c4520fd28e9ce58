//! `pegrl config`: the resolved configuration on stdout.

use crate::cli::args::ConfigArgs;
use crate::cli::output::say_raw;
use pegrl::config::overlay;
use pegrl::error::Result;

pub(crate) fn run(args: ConfigArgs) -> Result<()> {
    let cfg = overlay::resolve(args.experiment, args.overlay.config.as_deref())?;
    if args.reference {
        say_raw!("{}", overlay::reference_text(&cfg))
    } else {
        say_raw!("{}", cfg.to_toml())
    }
}
