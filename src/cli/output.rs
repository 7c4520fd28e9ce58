//! Command output on standard output, every write checked.
//!
//! `println!` panics when stdout is a closed pipe and says nothing when it is full, so a
//! table could be lost without a sign. Every line of a command goes through [`emit`], whose
//! error is an ordinary [`Error`] that `main` reports with exit status 1:
//!
//! - a full disk or any other write error (`pegrl compare > /dev/full`): a message naming
//!   standard output and the system's error;
//! - a closed pipe (`pegrl compare | head -3`): no message, since the reader chose to stop
//!   reading (as `ls`, `git` or ripgrep behave), but still status 1 and not 0, so that
//!   `set -o pipefail` scripts and `pegrl check` never take an output that was cut short
//!   for a complete one, and not 141 (a signal), which scripts treat as a crash.
//!
//! Result files are written before anything is printed where the command writes both, so
//! a failed write to stdout leaves no half-written result. What stdout loses is part of
//! the command's output all the same: `pegrl run … > /dev/full` exits 1, as `pegrl --help`
//! into a full disk does, and its message says that the results are finished and whole
//! where they were written ([`results_written`]), so that a rerun finding them finished is
//! no surprise.

use pegrl::error::Error;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Where the command wrote its results, once they are finished ([`results_written`]).
static RESULTS: Mutex<Option<PathBuf>> = Mutex::new(None);

/// Say that the command's results are finished and whole in `path` (a folder or a file),
/// before it prints what it did: a failed write to stdout after this is told as output
/// lost beside whole results ([`results`]).
pub(crate) fn results_written(path: &Path) {
    *RESULTS.lock().unwrap_or_else(std::sync::PoisonError::into_inner) = Some(path.to_path_buf());
}

/// Where the command's finished results are, if it said so ([`results_written`]).
pub(crate) fn results() -> Option<PathBuf> {
    RESULTS.lock().unwrap_or_else(std::sync::PoisonError::into_inner).clone()
}

/// The path that names standard output in an [`Error::Io`].
pub(crate) const STDOUT: &str = "writing to standard output";

/// `println!` to stdout, checked: evaluates to `pegrl::error::Result<()>`.
macro_rules! say {
    ($($arg:tt)*) => { $crate::cli::output::emit(format_args!("{}\n", format_args!($($arg)*))) };
}

/// `print!` to stdout, checked, as [`say!`].
macro_rules! say_raw {
    ($($arg:tt)*) => { $crate::cli::output::emit(format_args!($($arg)*)) };
}

/// `eprintln!` without its panic when stderr cannot be written (a closed pipe): a message
/// that cannot be shown must not turn an outcome into a crash.
macro_rules! tell {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}

pub(crate) use {say, say_raw, tell};

/// Write `text` to stdout and flush it, so that an error surfaces at the line that caused it.
pub(crate) fn emit(text: std::fmt::Arguments<'_>) -> pegrl::error::Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_fmt(text).and_then(|()| out.flush()).map_err(|e| Error::io(STDOUT, e))
}

/// Whether `e` is a write to stdout that failed because its reader closed the pipe: the
/// one output error that ends the command without a message.
pub(crate) fn is_closed_pipe(e: &Error) -> bool {
    matches!(e, Error::Io { path, source }
        if path == Path::new(STDOUT) && source.kind() == std::io::ErrorKind::BrokenPipe)
}
