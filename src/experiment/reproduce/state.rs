//! The one checker of a reproduction's state: what every job, run folder, evaluation and
//! sweep of a reproduction folder holds against what its record says it should
//! ([`inspect`]), as structured problems ([`Problem`]).
//!
//! Its users differ only in what they do with the answer: `reproduce` runs, evaluates or
//! refuses each job of its invocation by its [`JobState`]; `compare` and `check` refuse a
//! folder with any problem ([`Inspection::refuse_reading`]); `merge` refuses one with any
//! problem but a sweep in its shards' parts, which it assembles
//! ([`Inspection::refuse_merging`]); `check` reuses a folder only when the record of the
//! reproduction it would run finds none.

use crate::config::ExperimentConfig;
use crate::error::{Error, Result};
use crate::experiment::reproduce::plan::{Job, Reproduction, config_hash};
use crate::experiment::shard::Shard;
use crate::experiment::sweep::{self, SweepRow};
use crate::store::layout::{CONFIG, EVAL_DIR, RECORD_FILE, SWEEP_DIR, run_dir};
use crate::store::manifest::{Depends, Manifest, Trust, sha256_hex, trust};
use crate::store::scan::{SeedFolder, evaluation_of, seed_folders};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// Most problems a refusal lists one by one.
const LISTED: usize = 20;

/// What a saved policy's evaluation folder (`eval/`) of a finished run holds.
#[derive(Debug, Clone, PartialEq)]
pub enum EvalState {
    /// No `DONE`.
    Missing,
    /// Its manifest fails.
    Damaged(String),
    /// Finished, its manifest intact: whether it is the run's default evaluation
    /// ([`evaluation_of`]).
    Finished {
        /// The default evaluation of the run's policy.
        default: bool,
    },
}

/// What a finished run folder holds.
#[derive(Debug, Clone)]
pub struct FinishedRun {
    /// Its manifest.
    pub manifest: Box<Manifest>,
    /// Its configuration as written (parsed, not validated: a file of an older layout still
    /// compares), `None` when it cannot be read.
    pub config: Option<ExperimentConfig>,
    /// Its saved policy's evaluation; `None` for an experiment that saves none.
    pub evaluation: Option<EvalState>,
}

/// The state of a job's folder.
#[derive(Debug, Clone)]
pub enum JobState {
    /// No folder.
    Missing,
    /// A folder without `DONE`.
    Unfinished,
    /// A `DONE` whose files fail it.
    Damaged(String),
    /// Finished.
    Finished(Box<FinishedRun>),
}

/// One job of the record and its folder.
#[derive(Debug, Clone)]
pub struct JobReport {
    /// The job.
    pub job: Job,
    /// Its folder.
    pub dir: PathBuf,
    /// Its shard, when the record is sharded.
    pub shard: Option<Shard>,
    /// What the folder holds.
    pub state: JobState,
}

/// How a finished folder is not the reproduction's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Foreign {
    /// A run of another configuration (or seed) than the record's.
    OtherConfiguration,
    /// A finished run outside the record's job list, which Table 3 would count.
    OutsideJobList,
    /// A learning run whose `eval/` is not its default evaluation, which Table 3 reads.
    NotDefaultEvaluation,
}

/// One thing that keeps a folder from being read as its reproduction.
#[derive(Debug, Clone, PartialEq)]
pub enum Problem {
    /// A job of the record with no folder.
    Missing {
        /// The job's folder.
        path: PathBuf,
        /// Its shard, when sharded.
        shard: Option<Shard>,
    },
    /// A job folder without `DONE`: still running, or killed.
    Unfinished {
        /// The job's folder.
        path: PathBuf,
        /// Its shard, when sharded.
        shard: Option<Shard>,
    },
    /// A finished folder whose manifest fails.
    Damaged {
        /// The folder.
        path: PathBuf,
        /// What differs.
        why: String,
    },
    /// A finished folder that is not the reproduction's.
    Foreign {
        /// The folder.
        path: PathBuf,
        /// How.
        why: Foreign,
    },
    /// The folders (and the record) were written under more than one dependency set,
    /// whose numbers may differ: each with a folder of it.
    MixedDependencies(Vec<(Depends, PathBuf)>),
    /// The record's sweep is not whole in `sweep/`, or a shard's part of it is missing.
    PartialSweep {
        /// The sweep's folder, or the part's.
        path: PathBuf,
        /// The part's shard and constants, for a part.
        part: Option<(Shard, usize)>,
    },
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let shard = |s: &Option<Shard>| s.map(|s| format!(" (shard {s})")).unwrap_or_default();
        match self {
            Problem::Missing { path, shard: s } => {
                write!(f, "{}: a job of {RECORD_FILE} missing{}", path.display(), shard(s))
            }
            Problem::Unfinished { path, shard: s } => write!(
                f,
                "{}: unfinished (no DONE: still running, or killed), a job of {RECORD_FILE}{}",
                path.display(),
                shard(s)
            ),
            Problem::Damaged { path, why } => {
                write!(f, "{}: fails its manifest (DONE): {why}", path.display())
            }
            Problem::Foreign { path, why } => write!(f, "{}: {}", path.display(), why.describe()),
            Problem::MixedDependencies(sets) => {
                let list: Vec<String> =
                    sets.iter().map(|(d, p)| format!("{d} (e.g. {})", p.display())).collect();
                write!(
                    f,
                    "written under {} different dependency sets, whose numbers may differ: {}",
                    sets.len(),
                    list.join("; ")
                )
            }
            Problem::PartialSweep { path, part: None } => write!(
                f,
                "{}: the sweep of {RECORD_FILE} is missing, unfinished, damaged or of another \
                 configuration (a sharded reproduction's sweep is assembled by `pegrl merge`)",
                path.display()
            ),
            Problem::PartialSweep { path, part: Some((s, cells)) } => write!(
                f,
                "shard {s}: {}/ (its {cells} constants of the sweep): missing, unfinished, \
                 damaged or of another configuration",
                path.display()
            ),
        }
    }
}

impl Foreign {
    fn describe(self) -> String {
        match self {
            Foreign::OtherConfiguration => {
                format!("a run of another configuration than {RECORD_FILE} records")
            }
            Foreign::OutsideJobList => format!(
                "a finished run outside the job list of {RECORD_FILE}, which Table 3 would count"
            ),
            Foreign::NotDefaultEvaluation => "not the default evaluation of the run's saved \
                policy (missing, unfinished, or replaced by an evaluation with other options), \
                which Table 3 reads"
                .to_string(),
        }
    }
}

/// Where the record's sweep stands.
#[derive(Debug, Clone, PartialEq)]
pub enum SweepState {
    /// The record has no sweep (or there is no record).
    None,
    /// `sweep/` holds it: finished, trusted, of the record's configuration and grid.
    Whole,
    /// Every shard's part holds its constants: merging assembles them.
    Parts {
        /// Their configuration.
        config: Box<ExperimentConfig>,
        /// Their rows, shard by shard.
        rows: Vec<SweepRow>,
    },
    /// Neither: the problems name what is missing.
    Incomplete,
}

/// What [`inspect`] found.
#[derive(Debug, Clone)]
pub struct Inspection {
    /// The folder inspected.
    pub dir: PathBuf,
    /// Every job of the record, in the job order; empty without a record.
    pub jobs: Vec<JobReport>,
    /// The record's sweep.
    pub sweep: SweepState,
    /// Every problem, in the order found.
    pub problems: Vec<Problem>,
}

/// Inspect the reproduction folder `dir` against `record` (the folder's own
/// `reproduction.toml`, or the record of a reproduction a caller would run), or, without a
/// record, every finished folder it holds on its own.
///
/// Every finished run, evaluation and sweep is held to the trust rule (its manifest) and to
/// one dependency set; a learning run needs its default evaluation when there is a record
/// or an `eval/` at all. With a record, too: every job finished, of the record's
/// configuration and seed, no finished run outside the job list, and the sweep whole in
/// `sweep/` or in its shards' parts.
pub fn inspect(dir: &Path, record: Option<&Reproduction>) -> Result<Inspection> {
    let folders = seed_folders(dir)?;
    let mut found = Found::new(record);
    for folder in &folders {
        found.folder(folder);
    }
    let mut jobs = Vec::new();
    if let Some(record) = record {
        for (position, job) in record.jobs().into_iter().enumerate() {
            jobs.push(found.job(dir, record, position, job, &folders));
        }
    }
    let sweep = found.sweep(dir);
    found.depends_once();
    Ok(Inspection { dir: dir.to_path_buf(), jobs, sweep, problems: found.problems })
}

/// The state of `dir` as [`inspect`] reads it, with the folder's own `reproduction.toml`
/// when it has one.
pub fn inspect_own(dir: &Path) -> Result<Inspection> {
    let record = Reproduction::read(dir)?;
    inspect(dir, record.as_ref())
}

/// What [`inspect`] gathers while it walks.
struct Found<'a> {
    record: Option<&'a Reproduction>,
    problems: Vec<Problem>,
    depends: Vec<(Depends, PathBuf)>,
    finished: BTreeMap<(crate::config::kind::ExperimentKind, u64), FinishedRun>,
}

impl<'a> Found<'a> {
    fn new(record: Option<&'a Reproduction>) -> Self {
        let mut depends = Vec::new();
        if let Some(r) = record {
            depends.push((r.depends.clone(), PathBuf::from(RECORD_FILE)));
        }
        Found { record, problems: Vec::new(), depends, finished: BTreeMap::new() }
    }

    fn note_depends(&mut self, manifest: Option<&Manifest>, path: &Path) {
        if let Some(m) = manifest
            && !self.depends.iter().any(|(d, _)| *d == m.depends)
        {
            self.depends.push((m.depends.clone(), path.to_path_buf()));
        }
    }

    /// A `seed-<k>` folder: its trust, its evaluation, whether the record has it.
    fn folder(&mut self, folder: &SeedFolder) {
        let path = &folder.path;
        let manifest = match &folder.trust {
            Trust::Unfinished => return,
            Trust::Damaged(why) => {
                self.problems.push(Problem::Damaged { path: path.clone(), why: why.clone() });
                return;
            }
            Trust::Intact(m) => m.clone(),
        };
        self.note_depends(Some(&manifest), path);
        let config = std::fs::read_to_string(path.join(CONFIG))
            .ok()
            .and_then(|t| toml::from_str::<ExperimentConfig>(&t).ok());
        let evaluation = folder.kind.learns().then(|| self.evaluation(path, config.as_ref()));
        let in_jobs = self.record.is_some_and(|r| {
            r.experiments.contains(&folder.kind) && (1..=r.seeds as u64).contains(&folder.seed)
        });
        if self.record.is_some() && !in_jobs {
            self.problems
                .push(Problem::Foreign { path: path.clone(), why: Foreign::OutsideJobList });
        }
        let run = FinishedRun { manifest, config, evaluation };
        self.finished.insert((folder.kind, folder.seed), run);
    }

    /// The evaluation of the run in `run` configured by `config`, its problems noted.
    fn evaluation(&mut self, run: &Path, config: Option<&ExperimentConfig>) -> EvalState {
        let eval = run.join(EVAL_DIR);
        let state = match trust(&eval) {
            Trust::Unfinished => EvalState::Missing,
            Trust::Damaged(why) => EvalState::Damaged(why),
            t => {
                self.note_depends(t.manifest(), &eval);
                let default = config.is_some_and(|c| evaluation_of(&eval, c).is_some());
                EvalState::Finished { default }
            }
        };
        match &state {
            EvalState::Damaged(why) => {
                self.problems.push(Problem::Damaged { path: eval, why: why.clone() })
            }
            EvalState::Finished { default: false, .. } => self
                .problems
                .push(Problem::Foreign { path: eval, why: Foreign::NotDefaultEvaluation }),
            EvalState::Missing if self.record.is_some() => self
                .problems
                .push(Problem::Foreign { path: eval, why: Foreign::NotDefaultEvaluation }),
            _ => {}
        }
        state
    }

    /// The report of the record's job at `position`.
    fn job(
        &mut self,
        dir: &Path,
        record: &Reproduction,
        position: usize,
        job: Job,
        folders: &[SeedFolder],
    ) -> JobReport {
        let path = run_dir(dir, job.kind, job.seed);
        let shard = record.shard_of(position);
        let folder = folders.iter().find(|f| f.kind == job.kind && f.seed == job.seed);
        let state = match folder.map(|f| &f.trust) {
            None if !path.is_dir() => {
                self.problems.push(Problem::Missing { path: path.clone(), shard });
                JobState::Missing
            }
            None | Some(Trust::Unfinished) => {
                self.problems.push(Problem::Unfinished { path: path.clone(), shard });
                JobState::Unfinished
            }
            Some(Trust::Damaged(why)) => JobState::Damaged(why.clone()),
            Some(_) => {
                let run = self.finished[&(job.kind, job.seed)].clone();
                let of_record = run.config.as_ref().is_some_and(|c| {
                    record.config_sha256.get(job.kind.name()) == Some(&config_hash(c))
                        && c.run.seed == job.seed
                });
                if !of_record {
                    self.problems.push(Problem::Foreign {
                        path: path.clone(),
                        why: Foreign::OtherConfiguration,
                    });
                }
                JobState::Finished(Box::new(run))
            }
        };
        JobReport { job, dir: path, shard, state }
    }

    /// The record's sweep: whole in `sweep/`, or in its shards' parts.
    fn sweep(&mut self, dir: &Path) -> SweepState {
        let sweep_dir = dir.join(SWEEP_DIR);
        let sweep_trust = trust(&sweep_dir);
        match &sweep_trust {
            Trust::Damaged(why) => {
                self.problems.push(Problem::Damaged { path: sweep_dir.clone(), why: why.clone() })
            }
            t => self.note_depends(t.manifest(), &sweep_dir),
        }
        let Some(record) = self.record.filter(|r| !r.sweep_grid.is_empty()) else {
            return SweepState::None;
        };
        let of_record = |folder: &Path| {
            ExperimentConfig::load(&folder.join(CONFIG)).ok().filter(|c| {
                record.config_sha256.get(SWEEP_DIR) == Some(&sha256_hex(c.to_toml().as_bytes()))
            })
        };
        // A damaged sweep is a problem above already: here only whether it is the record's.
        let whole = sweep::read_finished(&sweep_dir).ok().flatten().is_some_and(|sweep| {
            record.config_sha256.get(SWEEP_DIR)
                == Some(&sha256_hex(sweep.config.to_toml().as_bytes()))
                && sweep::grid_of(&sweep.rows) == record.sweep_grid
        });
        if whole {
            return SweepState::Whole;
        }
        if record.shards <= 1 {
            self.problems.push(Problem::PartialSweep { path: sweep_dir, part: None });
            return SweepState::Incomplete;
        }
        self.parts(dir, record, of_record)
    }

    /// The shards' parts of the record's sweep.
    fn parts(
        &mut self,
        dir: &Path,
        record: &Reproduction,
        of_record: impl Fn(&Path) -> Option<ExperimentConfig>,
    ) -> SweepState {
        let mut rows = Vec::new();
        let mut config = None;
        let mut whole = true;
        for index in 1..=record.shards {
            let shard = Shard { index, count: record.shards };
            let cells = sweep::part_cells(&record.sweep_grid, shard);
            if cells.is_empty() {
                continue;
            }
            let part = sweep::part_dir(dir, shard);
            match of_record(&part).and_then(|c| sweep::read_part(&part, &c, &cells).map(|r| (c, r)))
            {
                Some((c, r)) => {
                    self.note_depends(trust(&part).manifest(), &part);
                    rows.extend(r);
                    config = Some(c);
                }
                None => {
                    whole = false;
                    let path = part.strip_prefix(dir).unwrap_or(&part).to_path_buf();
                    self.problems
                        .push(Problem::PartialSweep { path, part: Some((shard, cells.len())) });
                }
            }
        }
        match config {
            Some(config) if whole => SweepState::Parts { config: Box::new(config), rows },
            _ => SweepState::Incomplete,
        }
    }

    /// One dependency set for everything, the record's included.
    fn depends_once(&mut self) {
        if self.depends.len() > 1 {
            self.problems.push(Problem::MixedDependencies(std::mem::take(&mut self.depends)));
        }
    }
}

impl Inspection {
    /// Refuse a folder that cannot be read as one reproduction (`compare`, `check`): any
    /// problem, a sweep in parts included (Table 3 reads `sweep/`).
    pub fn refuse_reading(&self) -> Result<()> {
        let mut problems = self.problems.clone();
        if matches!(self.sweep, SweepState::Parts { .. }) {
            problems.push(Problem::PartialSweep { path: self.dir.join(SWEEP_DIR), part: None });
        }
        self.refuse(
            &problems,
            "holds results that cannot be trusted as one reproduction (missing or unfinished \
             jobs, folders that fail their manifest (DONE), or runs of another configuration); \
             `pegrl reproduce` on the folder with the options of its reproduction.toml (shard \
             by shard for a sharded one, then `pegrl merge`) runs the missing or damaged jobs \
             and evaluates the saved policies again; runs of other configurations must be \
             moved elsewhere",
        )
    }

    /// Refuse a folder whose shards cannot be merged: any problem.
    pub fn refuse_merging(&self) -> Result<()> {
        self.refuse(
            &self.problems,
            "cannot be merged: its recorded jobs are not all finished and intact (merge runs \
             nothing; `pegrl reproduce` of the shards named, with the options of its \
             reproduction.toml, runs them)",
        )
    }

    fn refuse(&self, problems: &[Problem], why: &str) -> Result<()> {
        if problems.is_empty() {
            return Ok(());
        }
        let n = problems.len();
        let mut lines: Vec<String> = problems.iter().take(LISTED).map(|p| p.to_string()).collect();
        if n > LISTED {
            lines.push(format!("… and {} more", n - LISTED));
        }
        Err(Error::refused(
            format!("{} {why}:\n  - {}", self.dir.display(), lines.join("\n  - ")),
            None,
        ))
    }
}
