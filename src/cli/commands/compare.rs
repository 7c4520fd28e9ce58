//! `pegrl compare`: Table 3 of a reproduction folder beside the paper's rows.

use crate::cli::args::FolderArg;
use crate::cli::output::{say, say_raw, tell};
use crate::cli::paths;
use pegrl::error::{Error, Result};
use pegrl::report::table3::{Table3, robustness_pointer};
use pegrl::store::layout::TABLE3_MD;
use std::io::IsTerminal as _;
use std::path::Path;

/// Table 3 on stdout: on a terminal the compact table, elsewhere (a file, a pipe) the
/// Markdown that `table3.md` holds.
pub(crate) fn show_table(table: &Table3, dir: &Path) -> Result<()> {
    if std::io::stdout().is_terminal() {
        let width = console::Term::stdout().size_checked().map_or(120, |(_, w)| w);
        say_raw!("{}", table.compact(width))?;
        say!("The full table with its notes: {}", dir.join(TABLE3_MD).display())
    } else {
        say_raw!("{}", table.markdown())
    }
}

pub(crate) fn run(args: FolderArg) -> Result<()> {
    let dir = args.dir;
    paths::existing_folder(&dir, paths::REPRODUCTION)?;
    let table = pegrl::workflow::compare(&dir)?;
    // The table is shown before the files are written, so that a folder that cannot be
    // written (read-only, full) still shows it; the files are written even when stdout
    // fails, and the first error is the one reported.
    let shown = show_table(&table, &dir).and_then(|()| match robustness_pointer(&dir) {
        Some(pointer) => say!("\n{pointer}"),
        None => Ok(()),
    });
    let written = table.write(&dir).map_err(|e| {
        Error::Other(format!(
            "cannot write Table 3 into {} ({e}); the table was printed before the attempt",
            dir.display()
        ))
    });
    if let Ok((md, csv)) = &written {
        crate::cli::output::results_written(&dir);
        // On stderr too, so that the table is found when stdout went nowhere (`>&-`, which
        // the Rust runtime turns into /dev/null before main, so it cannot be detected).
        tell!("compare: Table 3 written to {} and {}", md.display(), csv.display());
    }
    shown.and(written).map(|_| ())
}
