//! Shards: the slices of a reproduction's job list that separate invocations (a Slurm
//! array's tasks, say) run.

use crate::error::{Error, Result};
use std::fmt;
use std::str::FromStr;

/// One slice of the job list: shard `index` of `count`, 1-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Which slice, 1 … count.
    pub index: usize,
    /// How many slices.
    pub count: usize,
}

impl Shard {
    /// Shard `index` of `count`; [`Error::Argument`] `shard` unless 1 ≤ index ≤ count.
    pub fn new(index: usize, count: usize) -> Result<Self> {
        if count == 0 || index == 0 || index > count {
            return Err(Error::argument(
                "shard",
                format!("{index}/{count} needs 1 ≤ I ≤ N (I/N, e.g. 2/3 for the second of three)"),
            ));
        }
        Ok(Shard { index, count })
    }

    /// Whether the job at `position` (0-based, in the fixed job order) belongs to this shard.
    pub fn contains(&self, position: usize) -> bool {
        position % self.count == self.index - 1
    }

    /// The shard of a Slurm array task: `SLURM_ARRAY_TASK_ID` − `SLURM_ARRAY_TASK_MIN` + 1
    /// of `SLURM_ARRAY_TASK_COUNT` (so `--array=1-8` and `--array=0-7` both give 1/8 …
    /// 8/8), read through `var`. An array with a step (`--array=1-8:2`) is refused: its
    /// task ids do not number the shards.
    pub fn from_slurm(var: impl Fn(&str) -> Option<String>) -> std::result::Result<Self, String> {
        let get = |name: &str| -> std::result::Result<usize, String> {
            let text = var(name).ok_or_else(|| {
                format!("`slurm` reads {name}, which is not set: run it inside `sbatch --array`")
            })?;
            text.trim()
                .parse::<usize>()
                .map_err(|_| format!("{name} = `{text}` is not a whole number ≥ 0"))
        };
        let (id, count) = (get("SLURM_ARRAY_TASK_ID")?, get("SLURM_ARRAY_TASK_COUNT")?);
        if count == 0 {
            return Err("`slurm`: SLURM_ARRAY_TASK_COUNT is 0, but an array has at least one \
                        task (e.g. --array=1-8 has 8)"
                .to_string());
        }
        let min = get("SLURM_ARRAY_TASK_MIN").unwrap_or(1);
        let max = get("SLURM_ARRAY_TASK_MAX").ok();
        // Checked: a MAX below MIN would wrap (or panic in a debug build) in MAX + 1 − MIN.
        let spans_count =
            |max: usize| max.checked_add(1).and_then(|m| m.checked_sub(min)) == Some(count);
        if id < min || max.is_some_and(|max| !spans_count(max)) {
            let max = max.map_or_else(|| "not set".to_string(), |m| m.to_string());
            return Err(format!(
                "`slurm` needs an array of consecutive task ids (e.g. --array=1-8), got \
                 SLURM_ARRAY_TASK_ID {id}, MIN {min}, MAX {max}, COUNT {count}"
            ));
        }
        if count == 1 && id != 1 {
            // A task resubmitted alone (`--array=3`) is no longer numbered among its shards.
            return Err(format!(
                "`slurm`: a one-task array (task {id}) does not say how many shards there \
                 are: give the shard as {id}/N with the reproduction's shard count"
            ));
        }
        let index = id - min + 1;
        if index > count {
            return Err(format!(
                "`slurm`: SLURM_ARRAY_TASK_ID {id} is past the array's last task: MIN {min} and \
                 COUNT {count} number the tasks {min} to {}",
                min.saturating_add(count - 1)
            ));
        }
        Shard::new(index, count).map_err(|e| match e {
            Error::Argument { message, .. } => message,
            other => other.to_string(),
        })
    }
}

impl FromStr for Shard {
    /// The message alone: the command line's parser puts the flag's name before it.
    type Err = String;
    /// Parse `I/N`, e.g. `2/3`, or `slurm` for [`Shard::from_slurm`] of the environment.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if s.trim() == "slurm" {
            return Shard::from_slurm(|name| std::env::var(name).ok());
        }
        let usage = || format!("expected I/N with 1 ≤ I ≤ N, e.g. 2/3, or slurm, got `{s}`");
        let (i, n) = s.split_once('/').ok_or_else(usage)?;
        let i = i.trim().parse::<usize>().map_err(|_| usage())?;
        let n = n.trim().parse::<usize>().map_err(|_| usage())?;
        Shard::new(i, n).map_err(|_| usage())
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_parses_and_rejects() {
        assert_eq!("2/3".parse::<Shard>().unwrap(), Shard { index: 2, count: 3 });
        assert_eq!(" 1 / 1 ".trim().parse::<Shard>().unwrap(), Shard { index: 1, count: 1 });
        for bad in ["0/3", "4/3", "1/0", "3", "a/b", "1/2/3", "-1/2"] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(e.contains("1 ≤ I ≤ N") && e.contains(&format!("`{bad}`")), "{bad}: {e}");
        }
    }

    #[test]
    fn a_slurm_array_numbers_the_shards_from_its_first_task() {
        fn env<'a>(vars: &'a [(&str, &str)]) -> impl Fn(&str) -> Option<String> + 'a {
            move |name: &str| vars.iter().find(|(k, _)| *k == name).map(|(_, v)| v.to_string())
        }
        let zero_based = [
            ("SLURM_ARRAY_TASK_ID", "0"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_MAX", "7"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
        ];
        assert_eq!(Shard::from_slurm(env(&zero_based)), Ok(Shard { index: 1, count: 8 }));
        let last = [("SLURM_ARRAY_TASK_ID", "8"), ("SLURM_ARRAY_TASK_COUNT", "8")];
        assert_eq!(Shard::from_slurm(env(&last)), Ok(Shard { index: 8, count: 8 }));
        let beyond = [("SLURM_ARRAY_TASK_ID", "9"), ("SLURM_ARRAY_TASK_COUNT", "8")];
        let e = Shard::from_slurm(env(&beyond)).unwrap_err();
        assert!(e.contains("SLURM_ARRAY_TASK_ID 9") && e.contains("tasks 1 to 8"), "{e}");
        // No Rust debug forms (`Some(2)`) and no shard the user never typed (`1/0`).
        let empty = [("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "0")];
        let e = Shard::from_slurm(env(&empty)).unwrap_err();
        assert!(e.contains("SLURM_ARRAY_TASK_COUNT is 0") && !e.contains("1/0"), "{e}");
        let gap = [
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_MAX", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
        ];
        let e = Shard::from_slurm(env(&gap)).unwrap_err();
        assert!(e.contains("MAX 2, COUNT 8") && !e.contains("Some("), "{e}");
        let reversed = [
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_MIN", "5"),
            ("SLURM_ARRAY_TASK_MAX", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        assert!(Shard::from_slurm(env(&reversed)).unwrap_err().contains("MAX 2"));
        let below = [("SLURM_ARRAY_TASK_ID", "0"), ("SLURM_ARRAY_TASK_COUNT", "8")];
        let e = Shard::from_slurm(env(&below)).unwrap_err();
        assert!(e.contains("got SLURM_ARRAY_TASK_ID 0, MIN 1"), "one space, no indentation: {e}");
        let alone = [
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_MIN", "3"),
            ("SLURM_ARRAY_TASK_MAX", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "1"),
        ];
        assert!(Shard::from_slurm(env(&alone)).unwrap_err().contains("as 3/N"));
    }
}
