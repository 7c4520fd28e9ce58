//! The command line's own plumbing: the arguments (`args`), one file per command
//! (`commands`), errors as messages and exit codes (`exit`), checked output, progress on
//! stderr, the thread count.

pub(crate) mod args;
pub(crate) mod commands;
pub(crate) mod exit;
pub(crate) mod output;
pub(crate) mod paths;
pub(crate) mod progress;
pub(crate) mod threads;
