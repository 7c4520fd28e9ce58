//! The command line's own plumbing: checked output, progress on stderr, the thread count.

pub(crate) mod output;
pub(crate) mod progress;
pub(crate) mod threads;
