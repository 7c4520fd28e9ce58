//! What a reproduction is to hold: its options, its jobs in their fixed order, and the
//! record of them written to `DIR/reproduction.toml` when it starts ([`Reproduction`]).

use crate::config::kind::ExperimentKind;
use crate::config::overlay;
use crate::config::{ExperimentConfig, SELECTION_EPISODES, SELECTION_SEED};
use crate::error::{Error, Remedy, Result};
use crate::experiment::shard::Shard;
use crate::experiment::sweep;
use crate::store::layout::{RECORD_FILE, SWEEP_DIR};
use crate::store::manifest::{Depends, sha256_hex};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Most seeds one reproduction accepts (and an expectations file may ask for).
pub const MAX_SEEDS: usize = 10_000;

/// The `format` field of [`RECORD_FILE`].
pub const RECORD_FORMAT: &str = "pegrl-reproduction";

/// What `pegrl reproduce` does.
#[derive(Debug, Clone, PartialEq)]
pub struct ReproduceOptions {
    /// Seeds 1 … `seeds` for every experiment.
    pub seeds: usize,
    /// The output folder.
    pub out: PathBuf,
    /// Run only this slice of the jobs (no figures, no table).
    pub shard: Option<Shard>,
    /// Episodes of every experiment instead of each one's default (quick runs, tests).
    pub episodes: Option<usize>,
    /// The experiments; the job order follows [`ExperimentKind::ALL`] whatever the order
    /// given here, and duplicates count once.
    pub experiments: Vec<ExperimentKind>,
    /// An experiment file laid over every experiment's defaults
    /// ([`crate::config::overlay::resolve`]), e.g. to break the learners on
    /// purpose. It must not name `run.experiment`; its `run.seed` is replaced by each job's
    /// seed, and its `run.episodes` by `episodes` when that is given.
    pub overlay: Option<PathBuf>,
    /// The stiffness grid of the sweep: `None` for the configuration's
    /// `discrete.stiffness_actions` (A³ = 125 constants by default), an empty grid for no
    /// sweep (quick runs, tests).
    pub sweep_grid: Option<Vec<f64>>,
}

impl ReproduceOptions {
    /// All experiments, 10 seeds, the default episodes, unsharded, into `out`.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        ReproduceOptions {
            seeds: 10,
            out: out.into(),
            shard: None,
            episodes: None,
            experiments: ExperimentKind::ALL.to_vec(),
            overlay: None,
            sweep_grid: None,
        }
    }

    /// Check the options and the overlay's use; errors are [`Error::Argument`] naming the
    /// option, or the overlay's `run.experiment`.
    pub fn validate(&self) -> Result<()> {
        if !(1..=MAX_SEEDS).contains(&self.seeds) {
            return Err(Error::argument(
                "seeds",
                format!("must be in [1, {MAX_SEEDS}], got {}", self.seeds),
            ));
        }
        if self.episodes == Some(0) {
            return Err(Error::argument("episodes", "must be at least 1, got 0"));
        }
        if self.experiments.is_empty() {
            return Err(Error::argument("experiments", "no experiment to reproduce"));
        }
        overlay::require_no_experiment(
            self.overlay.as_deref(),
            "a reproduction lays the file over every experiment",
        )
    }

    /// The sweep's configuration and grid (empty for no sweep), checked.
    pub fn sweep(&self) -> Result<(ExperimentConfig, Vec<f64>)> {
        let cfg = sweep_config(self)?;
        let grid =
            self.sweep_grid.clone().unwrap_or_else(|| cfg.discrete.stiffness_actions.clone());
        if !grid.is_empty() {
            sweep::validate_grid(&grid, &cfg, "sweep_grid")?;
        }
        Ok((cfg, grid))
    }
}

/// One (experiment, seed) pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Job {
    /// The experiment.
    pub kind: ExperimentKind,
    /// The run seed.
    pub seed: u64,
}

impl Job {
    /// The job's resolved configuration: the built-in defaults of its experiment, with
    /// `opts.overlay` laid over them, its seed and, if given, `opts.episodes`. Validated.
    pub fn config(&self, opts: &ReproduceOptions) -> Result<ExperimentConfig> {
        let mut cfg = overlay::resolve(Some(self.kind), opts.overlay.as_deref())?;
        cfg.run.seed = self.seed;
        if let Some(n) = opts.episodes {
            cfg.run.episodes = n;
        }
        let file =
            opts.overlay.as_ref().map_or("<defaults>".to_string(), |p| p.display().to_string());
        cfg.validate(&file)?;
        Ok(cfg)
    }
}

/// The configuration of the reproduction's sweep: the `constant` experiment's defaults with
/// `opts.overlay`, [`SELECTION_EPISODES`] episodes on the selection starts ([`SELECTION_SEED`]);
/// its best constants are then scored on the evaluation starts
/// ([`crate::experiment::sweep::held_out`]). Its grid is `discrete.stiffness_actions`.
pub fn sweep_config(opts: &ReproduceOptions) -> Result<ExperimentConfig> {
    sweep::base_config(opts.overlay.as_deref(), SELECTION_EPISODES, SELECTION_SEED)
}

/// Every job of `opts`, unsharded, in the fixed order: experiments as in
/// [`ExperimentKind::ALL`], seeds 1 … N within each.
pub fn all_jobs(opts: &ReproduceOptions) -> Vec<Job> {
    ExperimentKind::ALL
        .into_iter()
        .filter(|k| opts.experiments.contains(k))
        .flat_map(|kind| (1..=opts.seeds as u64).map(move |seed| Job { kind, seed }))
        .collect()
}

/// The jobs of `opts`'s shard (all jobs when unsharded), in the fixed order.
pub fn jobs(opts: &ReproduceOptions) -> Vec<Job> {
    all_jobs(opts)
        .into_iter()
        .enumerate()
        .filter(|(p, _)| opts.shard.is_none_or(|s| s.contains(*p)))
        .map(|(_, j)| j)
        .collect()
}

/// SHA-256 of `cfg` with its seed set to 0: the same for every job of one experiment.
pub fn config_hash(cfg: &ExperimentConfig) -> String {
    let mut c = cfg.clone();
    c.run.seed = 0;
    sha256_hex(c.to_toml().as_bytes())
}

/// What a reproduction is to hold, written to `DIR/reproduction.toml` when it starts (by
/// whichever shard starts first) and checked by every later invocation and by merge: the
/// jobs are every experiment of `experiments` for seeds 1 … `seeds`, in the fixed order of
/// [`all_jobs`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reproduction {
    /// Always [`RECORD_FORMAT`].
    pub format: String,
    /// The version of the record's layout, 1.
    pub version: u32,
    /// The version of pegrl that started the reproduction.
    pub pegrl: String,
    /// The experiments, in the job order.
    pub experiments: Vec<ExperimentKind>,
    /// Seeds 1 … `seeds` of every experiment.
    pub seeds: usize,
    /// Number of jobs: experiments × seeds.
    pub jobs: usize,
    /// The shard count of the invocation that started it (1 unsharded): job p (0-based)
    /// belongs to shard p mod `shards` + 1.
    pub shards: usize,
    /// The sweep's stiffness grid; empty for no sweep.
    pub sweep_grid: Vec<f64>,
    /// SHA-256 of each experiment's resolved configuration with `run.seed = 0` (what
    /// every job's `config.toml` holds but its seed), and of the sweep's under `sweep`.
    pub config_sha256: BTreeMap<String, String>,
    /// What the results' bytes depend on, as every run's manifest records it.
    pub depends: Depends,
}

impl Reproduction {
    /// The record of `opts` with sweep grid `grid` (its configuration `sweep_cfg`).
    pub fn of(opts: &ReproduceOptions, grid: &[f64], sweep_cfg: &ExperimentConfig) -> Result<Self> {
        let experiments: Vec<ExperimentKind> =
            ExperimentKind::ALL.into_iter().filter(|k| opts.experiments.contains(k)).collect();
        let mut config_sha256 = BTreeMap::new();
        for &kind in &experiments {
            config_sha256
                .insert(kind.name().to_string(), config_hash(&Job { kind, seed: 1 }.config(opts)?));
        }
        if !grid.is_empty() {
            config_sha256.insert(SWEEP_DIR.to_string(), sha256_hex(sweep_cfg.to_toml().as_bytes()));
        }
        Ok(Reproduction {
            format: RECORD_FORMAT.to_string(),
            version: 1,
            pegrl: env!("CARGO_PKG_VERSION").to_string(),
            jobs: experiments.len() * opts.seeds,
            experiments,
            seeds: opts.seeds,
            shards: opts.shard.map_or(1, |s| s.count),
            sweep_grid: grid.to_vec(),
            config_sha256,
            depends: Depends::current(),
        })
    }

    /// Read `dir/reproduction.toml`, `None` if there is none.
    pub fn read(dir: &Path) -> Result<Option<Self>> {
        let path = dir.join(RECORD_FILE);
        if !path.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        let record: Reproduction = toml::from_str(&text).map_err(|e| {
            Error::format(&path, format!("not a reproduction record: {}", e.message().trim()))
        })?;
        if record.format != RECORD_FORMAT || record.version != 1 {
            return Err(Error::format(
                &path,
                format!("field `format`: expected {RECORD_FORMAT} version 1"),
            ));
        }
        Ok(Some(record))
    }

    /// Write `dir/reproduction.toml`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join(RECORD_FILE);
        let text = toml::to_string(self).map_err(|e| Error::format(&path, e.to_string()))?;
        let header = "# The job list of this reproduction, written when it started \
                      (docs/run-folders.md).\n";
        crate::io::write_atomic(&path, format!("{header}{text}").as_bytes())
    }

    /// The jobs, in the fixed order.
    pub fn jobs(&self) -> Vec<Job> {
        self.experiments
            .iter()
            .flat_map(|&kind| (1..=self.seeds as u64).map(move |seed| Job { kind, seed }))
            .collect()
    }

    /// The shard of the job at `position` of [`Reproduction::jobs`], when sharded.
    pub fn shard_of(&self, position: usize) -> Option<Shard> {
        (self.shards > 1).then(|| Shard { index: position % self.shards + 1, count: self.shards })
    }

    /// Refuse to go on in `dir`, whose record is `self`, with the reproduction `new`.
    pub fn check_same(&self, new: &Reproduction, dir: &Path) -> Result<()> {
        let path = dir.join(RECORD_FILE);
        if self.depends != new.depends {
            return refuse_other_depends(&path, &self.depends);
        }
        let mut what = Vec::new();
        for (differs, name) in [
            (self.experiments != new.experiments, "experiments"),
            (self.seeds != new.seeds, "seeds"),
            (self.sweep_grid != new.sweep_grid, "sweep grid"),
            (
                self.config_sha256 != new.config_sha256,
                "configuration (episodes, overlay, or defaults)",
            ),
            (self.pegrl != new.pegrl, "pegrl version"),
        ] {
            if differs {
                what.push(name);
            }
        }
        if !what.is_empty() {
            return Err(Error::refused(
                format!(
                    "{} records another configuration than this reproduction's (its {} differ), \
                     and only the options it was started with resume it",
                    path.display(),
                    what.join(", ")
                ),
                Some(Remedy::OtherFolder),
            ));
        }
        if new.shards > 1 && self.shards > 1 && new.shards != self.shards {
            return Err(Error::refused(
                format!(
                    "{} was started as {} shards, this invocation is one of {}: every shard of \
                     one reproduction must use the same count",
                    path.display(),
                    self.shards,
                    new.shards
                ),
                None,
            ));
        }
        Ok(())
    }
}

/// Refuse to go on with results of `dir`, written under `depends`, unless they are this
/// process's: a resumed reproduction must not mix numbers of two dependency sets.
pub fn refuse_other_depends(dir: &Path, depends: &Depends) -> Result<()> {
    let current = Depends::current();
    if *depends == current {
        return Ok(());
    }
    Err(Error::refused(
        format!(
            "{} was written under another dependency set than this pegrl's, so its numbers may \
             differ from what this machine computes and a reproduction would mix the two:\n  \
             written under: {depends}\n  this pegrl:    {current}\nresume it on a machine of the \
             first kind, or reproduce into another folder",
            dir.display()
        ),
        None,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_jobs_in_order() {
        let mut opts = ReproduceOptions::new("x");
        opts.seeds = 4;
        opts.experiments =
            vec![ExperimentKind::Sarsa, ExperimentKind::Constant, ExperimentKind::Sarsa];
        let all = all_jobs(&opts);
        // ALL order regardless of the order given, duplicates once.
        assert_eq!(all.len(), 8);
        assert_eq!(all[0], Job { kind: ExperimentKind::Constant, seed: 1 });
        assert_eq!(all[7], Job { kind: ExperimentKind::Sarsa, seed: 4 });
        let mut union = Vec::new();
        for i in 1..=3 {
            opts.shard = Some(Shard::new(i, 3).unwrap());
            let part = jobs(&opts);
            assert_eq!(part.len(), if i < 3 { 3 } else { 2 });
            union.extend(part);
        }
        union.sort_by_key(|j| all.iter().position(|a| a == j).unwrap());
        assert_eq!(union, all);
    }

    #[test]
    fn options_validate_naming_the_option() {
        let named = |o: &ReproduceOptions| match o.validate() {
            Err(Error::Argument { argument, .. }) => argument,
            other => panic!("expected an argument error, got {other:?}"),
        };
        let mut o = ReproduceOptions::new("x");
        assert!(o.validate().is_ok());
        o.seeds = 0;
        assert_eq!(named(&o), "seeds");
        o.seeds = 2;
        o.episodes = Some(0);
        assert_eq!(named(&o), "episodes");
        o.episodes = None;
        o.experiments.clear();
        assert_eq!(named(&o), "experiments");
    }
}
