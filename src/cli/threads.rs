//! How many worker threads the parallel commands use: the allocation, not the machine.
//!
//! On a cluster node, rayon's default (every CPU the node has) oversubscribes the CPUs
//! that the job was given. The count is, in this order:
//! 1. `--threads N`, if given;
//! 2. `SLURM_CPUS_PER_TASK`, if set (Slurm sets it for `--cpus-per-task`); a value that
//!    is not a whole number ≥ 1 is an error naming the variable, not a silent fallback;
//! 3. [`std::thread::available_parallelism`], which follows the CPU affinity mask and,
//!    on Linux, the cgroup's CPU quota (`taskset`, containers, Slurm without the variable).

use pegrl::error::{Error, Result};
use std::ffi::OsString;
use std::fmt;

/// The environment variable of Slurm's `--cpus-per-task`.
pub(crate) const SLURM_VAR: &str = "SLURM_CPUS_PER_TASK";

/// The thread count and where it came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Threads {
    pub(crate) count: usize,
    pub(crate) source: Source,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Source {
    Flag,
    Slurm,
    Available,
}

impl fmt::Display for Threads {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = if self.count == 1 { "" } else { "s" };
        let from = match self.source {
            Source::Flag => "--threads".to_string(),
            Source::Slurm => format!("{SLURM_VAR}={}", self.count),
            Source::Available => "the CPUs this process may use".to_string(),
        };
        write!(f, "{} worker thread{s} (from {from})", self.count)
    }
}

/// The thread count from the flag, the value of [`SLURM_VAR`] and the CPUs available
/// (a function, so that each rule can be tested without changing the environment).
pub(crate) fn choose(
    flag: Option<usize>,
    slurm: Option<OsString>,
    available: impl FnOnce() -> usize,
) -> Result<Threads> {
    if let Some(count) = flag {
        return Ok(Threads { count, source: Source::Flag });
    }
    if let Some(value) = slurm {
        let text = value.to_string_lossy();
        return match text.trim().parse::<usize>() {
            Ok(count) if count >= 1 => Ok(Threads { count, source: Source::Slurm }),
            _ => Err(Error::argument(
                "threads",
                format!(
                    "{SLURM_VAR} stands for it and must be a whole number ≥ 1 (the CPUs Slurm \
                     gave the task), got `{text}`: unset it or pass --threads N"
                ),
            )),
        };
    }
    Ok(Threads { count: available(), source: Source::Available })
}

/// [`choose`] from the process's environment, then build rayon's global pool with it.
pub(crate) fn configure(flag: Option<usize>) -> Result<Threads> {
    let threads = choose(flag, std::env::var_os(SLURM_VAR), || {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    })?;
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.count)
        .build_global()
        .map_err(|e| Error::Other(format!("cannot start {threads}: {e}")))?;
    Ok(threads)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flag_then_slurm_then_the_available_cpus() {
        let slurm = || Some(OsString::from("3"));
        assert_eq!(choose(Some(2), slurm(), || 8).unwrap().count, 2);
        assert_eq!(choose(Some(2), Some("0".into()), || 8).unwrap().source, Source::Flag);
        let t = choose(None, slurm(), || 8).unwrap();
        assert_eq!((t.count, t.source), (3, Source::Slurm));
        let t = choose(None, None, || 8).unwrap();
        assert_eq!((t.count, t.source), (8, Source::Available));
    }

    #[test]
    fn a_bad_slurm_value_is_an_error_naming_the_variable() {
        for bad in ["0", "", "four", "-2", "2.5"] {
            let e = choose(None, Some(bad.into()), || 8).unwrap_err().to_string();
            assert!(e.contains(SLURM_VAR) && e.contains(&format!("`{bad}`")), "{bad}: {e}");
            assert!(e.contains("--threads"), "{e}");
        }
    }
}
