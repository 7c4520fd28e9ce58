//! `pegrl robustness`: the robustness table of a reproduction folder.

use crate::cli::args::RobustnessArgs;
use crate::cli::commands::reproduce::robustness_lines;
use crate::cli::output::say;
use crate::cli::paths;
use crate::cli::progress::Stages;
use pegrl::error::Result;
use pegrl::store::layout::ROBUSTNESS_DIR;

pub(crate) fn run(args: RobustnessArgs) -> Result<()> {
    paths::existing_folder(&args.folder.dir, paths::REPRODUCTION)?;
    let stages = Stages::new();
    let outcome =
        pegrl::workflow::robustness(&args.folder.dir, args.episodes.episodes as usize, &stages);
    stages.finish();
    let outcome = outcome?;
    crate::cli::output::results_written(&args.folder.dir.join(ROBUSTNESS_DIR));
    say!("{}", robustness_lines(&outcome))
}
