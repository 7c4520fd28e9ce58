//! How many worker threads the parallel commands use: the allocation, not the machine.
//!
//! On a cluster node, rayon's default (every CPU the node has) oversubscribes the CPUs
//! that the job was given. The count is, in this order:
//! 1. `--threads N`, if given;
//! 2. `SLURM_CPUS_PER_TASK`, if set (Slurm sets it for `--cpus-per-task`); a value that
//!    is not a whole number ≥ 1 is an error naming the variable, not a silent fallback. A
//!    value above the CPUs this process may use is capped at them, and the cap is said:
//!    the variable describes the allocation, and when it claims more CPUs than the process
//!    can run on (a variable inherited from another job step, a typo like 100000), more
//!    threads than those CPUs only oversubscribe them;
//! 3. [`std::thread::available_parallelism`], which follows the CPU affinity mask and,
//!    on Linux, the cgroup's CPU quota (`taskset`, containers, Slurm without the variable).

use pegrl::error::{Error, Result};
use std::ffi::OsString;
use std::fmt;

/// The environment variable of Slurm's `--cpus-per-task`.
pub(crate) const SLURM_VAR: &str = "SLURM_CPUS_PER_TASK";

/// The most worker threads `--threads` asks for: beyond it a typo, not a machine.
pub(crate) const MAX_THREADS: u64 = 4096;

/// The thread count and where it came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Threads {
    pub(crate) count: usize,
    pub(crate) source: Source,
    /// The count the source asked for when it was capped at the CPUs available.
    pub(crate) capped_from: Option<usize>,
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
            Source::Slurm => format!("{SLURM_VAR}={}", self.capped_from.unwrap_or(self.count)),
            Source::Available => "the CPUs this process may use".to_string(),
        };
        let cap = match self.capped_from {
            Some(_) => format!(", capped at the {} CPUs this process may use", self.count),
            None => String::new(),
        };
        write!(f, "{} worker thread{s} (from {from}{cap})", self.count)
    }
}

/// The thread count from the flag, the value of [`SLURM_VAR`] and the CPUs available
/// (a function, so that each rule can be tested without changing the environment). The
/// flag is taken as given (its parser bounds it by [`MAX_THREADS`]); Slurm's value is
/// capped at the CPUs available.
pub(crate) fn choose(
    flag: Option<usize>,
    slurm: Option<OsString>,
    available: impl FnOnce() -> usize,
) -> Result<Threads> {
    if let Some(count) = flag {
        return Ok(Threads { count, source: Source::Flag, capped_from: None });
    }
    if let Some(value) = slurm {
        let text = value.to_string_lossy();
        return match text.trim().parse::<usize>() {
            Ok(asked) if asked >= 1 => {
                let cpus = available().max(1);
                let (count, capped_from) =
                    if asked > cpus { (cpus, Some(asked)) } else { (asked, None) };
                Ok(Threads { count, source: Source::Slurm, capped_from })
            }
            _ => Err(Error::argument(
                "threads",
                format!(
                    "{SLURM_VAR} stands for it and must be a whole number ≥ 1 (the CPUs Slurm \
                     gave the task), got `{text}`: unset it or pass --threads N"
                ),
            )),
        };
    }
    Ok(Threads { count: available(), source: Source::Available, capped_from: None })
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
        let t = choose(None, Some("100000".into()), || 8).unwrap();
        assert_eq!((t.count, t.source.clone(), t.capped_from), (8, Source::Slurm, Some(100000)));
        assert_eq!(
            t.to_string(),
            "8 worker threads (from SLURM_CPUS_PER_TASK=100000, capped at the 8 CPUs this process may use)"
        );
        assert_eq!(choose(None, Some("8".into()), || 8).unwrap().capped_from, None);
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
