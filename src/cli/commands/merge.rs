//! `pegrl merge`: Table 3 and the figures of a sharded reproduction.

use crate::cli::args::FolderArg;
use crate::cli::commands::compare::show_table;
use crate::cli::output::say;
use crate::cli::paths;
use pegrl::error::Result;

pub(crate) fn run(args: FolderArg) -> Result<()> {
    let dir = args.dir;
    paths::existing_folder(&dir, paths::REPRODUCTION)?;
    let aggregate = pegrl::workflow::merge(&dir)?;
    crate::cli::output::results_written(&dir);
    show_table(&aggregate.table, &dir)?;
    say!("merge: {} figures and Table 3 in {}", aggregate.figures.len(), dir.display())?;
    say!(
        "the robustness table is evaluation work merge does not run: `pegrl robustness {}` makes it",
        dir.display()
    )
}
