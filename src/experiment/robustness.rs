//! `pegrl robustness`: every method of a reproduction evaluated, greedily and learning
//! nothing, under shifted start poses and shifted physics, one factor at a time around the
//! training distribution (issue 14; the paper's claims of §3.3–3.5).
//!
//! The methods: the saved policy of every finished SARSA and DDPG run of the reproduction
//! folder (one evaluation per seed), the fuzzy controller, and the best constant stiffness
//! of the reproduction's sweep (`sweep/`, best mean reward over the whole grid, as
//! [`crate::report::Baseline::best`]).
//!
//! The conditions ([`CONDITIONS`]): the training condition itself (every default, what
//! each run's `eval/` holds), then each factor at three levels with every other field at
//! its training value:
//! - `tilt`: initial tilt `task.tilt_deg` 0–5°, 5–10° (training), 10–15°;
//! - `offset`: initial lateral offset `task.offset_mm` 0–0.75, 0.75–1.5 mm (both inside the
//!   training range 0–1.5) and 1.5–2 mm, past the 1.5 mm radial clearance;
//! - `friction`: Coulomb `contact.friction` μ 0.2, 0.3 (training), 0.5;
//! - `bias`: `sensor.residual_bias_force_n` 0 (training), 0.2, 0.5 N on each force channel
//!   — bias that the calibrated gravity compensation leaves in every reading;
//! - `clearance`: diametral clearance 1, 2.5, 3 mm (training): `geometry.hole_diameter_mm`
//!   is the peg's diameter plus it, and `task.offset_mm` becomes 0 … the radial clearance,
//!   as in the shipped overlays `experiments/clearance-*.toml` (the training offset range
//!   is the 3 mm hole's radial clearance).
//!
//! Every evaluation runs [`EVAL_EPISODES`] episodes (or `--episodes`) with the evaluation
//! seed [`EVAL_SEED`]: at one condition, every method starts from the same held-out poses
//! with the same calibration, and the configurations are checked to agree in every field
//! of the task and the physics before anything runs.
//!
//! Layout of `DIR/robustness/`: `<condition>/<method>/seed-<k>/` for a learner's seed,
//! `<condition>/<method>/` for fuzzy and the constant; each holds the evaluation's resolved
//! `config.toml` (the condition shows there), its `episodes.csv`, a `policy.txt` naming the
//! policy file and its SHA-256 (learners), and last `DONE`, the folder's manifest
//! ([`crate::store::manifest`], the evaluated policy's SHA-256 in it). An evaluation of
//! the run's policy under that `config.toml` repeats a learner's evaluation with its steps. A folder whose
//! manifest holds, with the same configuration and the same policy, is skipped, so an interrupted
//! `pegrl robustness` resumes. The table, the verdicts and the figure are
//! [`crate::report::robustness`].

use crate::config::kind::ExperimentKind;
use crate::config::{EVAL_EPISODES, EVAL_SEED, ExperimentConfig, MAX_EPISODES, eval_config};
use crate::error::{Error, Result};
use crate::experiment::run::{evaluate as evaluate_policy, run};
use crate::experiment::sweep;
use crate::io::write_atomic;
use crate::store::claim::claim_beside;
use crate::store::layout::{
    CONFIG, EPISODES, FolderKind, POLICY_SOURCE, ROBUSTNESS_DIR, SWEEP_CSV, SWEEP_DIR, seed_folder,
};
use crate::store::manifest::{self, Trust};
use crate::store::policy::{Policy, load_policy, policy_path};
use crate::store::record::{EpisodeRecord, read_episodes, write_episodes};
use crate::store::scan::finished_runs;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// A shifted factor (or none: the training condition).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Factor {
    /// Every field at its training value.
    Training,
    /// Initial tilt range, `task.tilt_deg`.
    Tilt,
    /// Initial lateral offset range, `task.offset_mm`.
    Offset,
    /// Coulomb friction coefficient, `contact.friction`.
    Friction,
    /// Residual force bias after compensation, `sensor.residual_bias_force_n`.
    Bias,
    /// Diametral clearance, `geometry.hole_diameter_mm` − `geometry.peg_diameter_mm`.
    Clearance,
}

impl Factor {
    /// The shifted factors, in the order of the table and the figure's panels.
    pub const SHIFTED: [Factor; 5] =
        [Factor::Tilt, Factor::Offset, Factor::Friction, Factor::Bias, Factor::Clearance];

    /// The name in `robustness.csv` and in metric names.
    pub fn name(self) -> &'static str {
        match self {
            Factor::Training => "training",
            Factor::Tilt => "tilt",
            Factor::Offset => "offset",
            Factor::Friction => "friction",
            Factor::Bias => "bias",
            Factor::Clearance => "clearance",
        }
    }

    /// What a level of the factor is, with its unit (figure axes, table headers).
    pub fn describe(self) -> &'static str {
        match self {
            Factor::Training => "training condition",
            Factor::Tilt => "initial tilt, °",
            Factor::Offset => "initial lateral offset, mm",
            Factor::Friction => "friction coefficient μ",
            Factor::Bias => "residual force bias per channel, N",
            Factor::Clearance => "diametral clearance, mm",
        }
    }
}

/// What a condition sets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setting {
    /// Nothing: the training condition.
    Training,
    /// A range of the start distribution, `[low, high]`.
    Range([f64; 2]),
    /// One value.
    Value(f64),
}

/// One shifted condition: a factor at one level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Condition {
    /// The factor.
    pub factor: Factor,
    /// The level as written in `robustness.csv`: `10-15`, `0.5`, `default`.
    pub level: &'static str,
    /// What it sets.
    pub setting: Setting,
    /// Whether this level is (inside) the training distribution of the defaults; under an
    /// overlay, [`Condition::inside_training`] says.
    pub training: bool,
}

/// The training condition, then every factor's levels (issue 14's grid).
pub const CONDITIONS: [Condition; 16] = [
    Condition {
        factor: Factor::Training,
        level: "default",
        setting: Setting::Training,
        training: true,
    },
    Condition {
        factor: Factor::Tilt,
        level: "0-5",
        setting: Setting::Range([0.0, 5.0]),
        training: false,
    },
    Condition {
        factor: Factor::Tilt,
        level: "5-10",
        setting: Setting::Range([5.0, 10.0]),
        training: true,
    },
    Condition {
        factor: Factor::Tilt,
        level: "10-15",
        setting: Setting::Range([10.0, 15.0]),
        training: false,
    },
    Condition {
        factor: Factor::Offset,
        level: "0-0.75",
        setting: Setting::Range([0.0, 0.75]),
        training: true,
    },
    Condition {
        factor: Factor::Offset,
        level: "0.75-1.5",
        setting: Setting::Range([0.75, 1.5]),
        training: true,
    },
    Condition {
        factor: Factor::Offset,
        level: "1.5-2",
        setting: Setting::Range([1.5, 2.0]),
        training: false,
    },
    Condition {
        factor: Factor::Friction,
        level: "0.2",
        setting: Setting::Value(0.2),
        training: false,
    },
    Condition {
        factor: Factor::Friction,
        level: "0.3",
        setting: Setting::Value(0.3),
        training: true,
    },
    Condition {
        factor: Factor::Friction,
        level: "0.5",
        setting: Setting::Value(0.5),
        training: false,
    },
    Condition { factor: Factor::Bias, level: "0", setting: Setting::Value(0.0), training: true },
    Condition { factor: Factor::Bias, level: "0.2", setting: Setting::Value(0.2), training: false },
    Condition { factor: Factor::Bias, level: "0.5", setting: Setting::Value(0.5), training: false },
    Condition {
        factor: Factor::Clearance,
        level: "1",
        setting: Setting::Value(1.0),
        training: false,
    },
    Condition {
        factor: Factor::Clearance,
        level: "2.5",
        setting: Setting::Value(2.5),
        training: false,
    },
    Condition {
        factor: Factor::Clearance,
        level: "3",
        setting: Setting::Value(3.0),
        training: true,
    },
];

impl Condition {
    /// The condition's key in folder and metric names: `<factor>_<level>` with the level's
    /// `-` written `_` (`tilt_10_15`, `offset_1.5_2`, `friction_0.5`), `training` alone.
    pub fn key(&self) -> String {
        match self.factor {
            Factor::Training => "training".to_string(),
            f => format!("{}_{}", f.name(), self.level.replace('-', "_")),
        }
    }

    /// The condition of `key` ([`Condition::key`]).
    pub fn of_key(key: &str) -> Option<&'static Condition> {
        CONDITIONS.iter().find(|c| c.key() == key)
    }

    /// Every condition's key, for messages.
    pub fn keys() -> Vec<String> {
        CONDITIONS.iter().map(Condition::key).collect()
    }

    /// Whether this level is (inside) the training distribution of `base`, the evaluation
    /// configuration of the training condition: a range inside `base`'s, or `base`'s value.
    /// For the defaults, [`Condition::training`]; an overlay (`experiments/clearance-1mm.toml`)
    /// moves it.
    pub fn inside_training(&self, base: &ExperimentConfig) -> bool {
        let inside = |r: [f64; 2], b: [f64; 2]| r[0] >= b[0] && r[1] <= b[1];
        match (self.factor, self.setting) {
            (Factor::Training, _) => true,
            (Factor::Tilt, Setting::Range(r)) => inside(r, base.task.tilt_deg),
            (Factor::Offset, Setting::Range(r)) => inside(r, base.task.offset_mm),
            (Factor::Friction, Setting::Value(mu)) => mu == base.contact.friction,
            (Factor::Bias, Setting::Value(b)) => [b; 3] == base.sensor.residual_bias_force_n,
            (Factor::Clearance, Setting::Value(c)) => {
                // 1e-9 mm: the difference of two diameters given to a few decimals.
                (base.geometry.hole_diameter_mm - base.geometry.peg_diameter_mm - c).abs() < 1e-9
            }
            _ => false,
        }
    }

    /// `cfg` under this condition. Only the factor's fields change.
    pub fn apply(&self, cfg: &ExperimentConfig) -> ExperimentConfig {
        let mut cfg = cfg.clone();
        match (self.factor, self.setting) {
            (Factor::Tilt, Setting::Range(r)) => cfg.task.tilt_deg = r,
            (Factor::Offset, Setting::Range(r)) => cfg.task.offset_mm = r,
            (Factor::Friction, Setting::Value(mu)) => cfg.contact.friction = mu,
            (Factor::Bias, Setting::Value(b)) => cfg.sensor.residual_bias_force_n = [b; 3],
            (Factor::Clearance, Setting::Value(c)) => {
                cfg.geometry.hole_diameter_mm = cfg.geometry.peg_diameter_mm + c;
                cfg.task.offset_mm = [0.0, c / 2.0];
            }
            _ => {}
        }
        cfg
    }
}

/// A method of the robustness table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Method {
    /// The saved SARSA policies, one per seed.
    Sarsa,
    /// The saved DDPG actors, one per seed.
    Ddpg,
    /// The fuzzy stiffness controller.
    Fuzzy,
    /// The best constant stiffness of the sweep.
    Constant,
}

impl Method {
    /// Every method, in the table's order.
    pub const ALL: [Method; 4] = [Method::Sarsa, Method::Ddpg, Method::Fuzzy, Method::Constant];

    /// The name in `robustness.csv` and in metric names (an experiment's name).
    pub fn name(self) -> &'static str {
        self.kind().name()
    }

    /// The experiment whose runs the method comes from.
    pub fn kind(self) -> ExperimentKind {
        match self {
            Method::Sarsa => ExperimentKind::Sarsa,
            Method::Ddpg => ExperimentKind::Ddpg,
            Method::Fuzzy => ExperimentKind::Fuzzy,
            Method::Constant => ExperimentKind::Constant,
        }
    }

    /// The method of an experiment, if the table has one.
    pub fn of_kind(kind: ExperimentKind) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.kind() == kind)
    }
}

/// One thing to evaluate under every condition: a method, its seed (learners) and its
/// training-condition evaluation configuration.
#[derive(Debug, Clone)]
pub struct Subject {
    /// The method.
    pub method: Method,
    /// The learner's run seed; `None` for fuzzy and the constant.
    pub seed: Option<u64>,
    /// The evaluation configuration at the training condition.
    pub config: ExperimentConfig,
    /// The saved policy (learners) and the line of [`POLICY_SOURCE`] that names it.
    pub policy: Option<(Policy, String)>,
    /// SHA-256 of the saved policy's file (learners), as the evaluation's manifest records it.
    pub policy_sha256: Option<String>,
}

impl Subject {
    /// The evaluation folder of this subject under `condition`, inside `out`
    /// (`DIR/robustness`).
    pub fn dir(&self, out: &Path, condition: &Condition) -> PathBuf {
        let dir = out.join(condition.key()).join(self.method.name());
        match self.seed {
            Some(seed) => dir.join(seed_folder(seed)),
            None => dir,
        }
    }
}

/// What `pegrl robustness` does.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustnessOptions {
    /// The reproduction folder.
    pub dir: PathBuf,
    /// Episodes per evaluation (default [`EVAL_EPISODES`]).
    pub episodes: usize,
}

impl RobustnessOptions {
    /// The default episodes on the reproduction folder `dir`.
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        RobustnessOptions { dir: dir.into(), episodes: EVAL_EPISODES }
    }
}

/// One finished evaluation.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// Index into [`CONDITIONS`].
    pub condition: usize,
    /// The method.
    pub method: Method,
    /// The learner's seed.
    pub seed: Option<u64>,
    /// Its episodes.
    pub episodes: Vec<EpisodeRecord>,
    /// Whether the condition is inside the training distribution of the subject's runs
    /// ([`Condition::inside_training`]).
    pub training: bool,
}

/// What a robustness pass did.
#[derive(Debug, Clone)]
pub struct RobustnessRun {
    /// Every evaluation, in [`CONDITIONS`] order, then subject order.
    pub evaluations: Vec<Evaluation>,
    /// Evaluations run now (the others were finished already).
    pub ran: usize,
    /// The best constant's stiffness, when the folder has a finished sweep.
    pub constant: Option<[f64; 3]>,
    /// Methods left out, with why.
    pub missing: Vec<String>,
}

/// Read a run folder's resolved configuration, checking that it is `kind`'s.
fn run_config(dir: &Path, kind: ExperimentKind) -> Result<ExperimentConfig> {
    let path = dir.join(CONFIG);
    let cfg = ExperimentConfig::load(&path)?;
    if cfg.run.experiment != kind {
        return Err(Error::format(
            &path,
            format!("a run of {} in the folder of {kind}", cfg.run.experiment),
        ));
    }
    Ok(cfg)
}

/// The fingerprint of a policy file, to tell a retrained policy from the one an
/// evaluation folder holds: its path inside the reproduction folder `dir` (so that another
/// spelling of `dir` changes nothing), its SHA-256, stable across Rust releases unlike
/// `std`'s hasher, and its size; and the SHA-256 alone, for the manifest.
fn fingerprint(dir: &Path, path: &Path) -> Result<(String, String)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let sha = manifest::sha256_hex(&bytes);
    let inside = path.strip_prefix(dir).unwrap_or(path);
    Ok((format!("{} sha256 {sha} {} bytes", inside.display(), bytes.len()), sha))
}

/// The subjects of the reproduction folder `dir`: every finished SARSA and DDPG run with
/// its saved policy, fuzzy (its lowest finished seed's configuration: fuzzy learns
/// nothing, so every seed evaluates alike), and the sweep's best constant. Methods
/// without runs are left out and named in [`Subjects::missing`]. A run or sweep whose
/// manifest fails is refused.
pub fn subjects(dir: &Path, episodes: usize) -> Result<Subjects> {
    let mut out = Vec::new();
    let mut missing = Vec::new();
    let eval = |cfg: &ExperimentConfig| {
        let mut e = eval_config(cfg);
        e.run.episodes = episodes;
        e
    };
    for method in [Method::Sarsa, Method::Ddpg] {
        let kind = method.kind();
        let runs = finished_runs(dir, kind)?;
        if runs.is_empty() {
            missing.push(format!("{kind}: no finished run in {}", dir.join(kind.name()).display()));
        }
        for (seed, run) in runs {
            out.push(learner(dir, method, seed, &run, &eval)?);
        }
    }
    match finished_runs(dir, ExperimentKind::Fuzzy)?.first() {
        Some((_, run)) => {
            let cfg = run_config(run, ExperimentKind::Fuzzy)?;
            out.push(Subject {
                method: Method::Fuzzy,
                seed: None,
                config: eval(&cfg),
                policy: None,
                policy_sha256: None,
            });
        }
        None => missing.push(format!("fuzzy: no finished run in {}", dir.join("fuzzy").display())),
    }
    let constant = best_constant(dir, episodes)?;
    match &constant {
        Some(subject) => out.push(subject.clone()),
        None => missing.push(format!(
            "constant: no finished sweep in {} (a reproduction without its sweep)",
            dir.join(SWEEP_DIR).display()
        )),
    }
    let constant = constant.map(|s| s.config.constant.stiffness);
    Ok(Subjects { list: out, constant, missing })
}

/// The subject of the learner `method`'s finished run `run` of seed `seed`, evaluated
/// under `eval` of its configuration.
fn learner(
    dir: &Path,
    method: Method,
    seed: u64,
    run: &Path,
    eval: &dyn Fn(&ExperimentConfig) -> ExperimentConfig,
) -> Result<Subject> {
    let kind = method.kind();
    let cfg = run_config(run, kind)?;
    let path = policy_path(run, kind).expect("a learner saves a policy");
    if !path.is_file() {
        return Err(Error::refused(
            format!(
                "{} is a finished run without its saved policy {}: remove the folder and                  reproduce again",
                run.display(),
                path.display()
            ),
            None,
        ));
    }
    let policy = load_policy(&path)?;
    let (source, sha) = fingerprint(dir, &path)?;
    Ok(Subject {
        method,
        seed: Some(seed),
        config: eval(&cfg),
        policy: Some((policy, source)),
        policy_sha256: Some(sha),
    })
}

/// The subject of the best constant of the finished sweep of `dir`, if it has one.
fn best_constant(dir: &Path, episodes: usize) -> Result<Option<Subject>> {
    let sweep_dir = dir.join(SWEEP_DIR);
    let Some(sweep) = sweep::read_finished(&sweep_dir)? else { return Ok(None) };
    let best = sweep::best(&sweep.rows)
        .ok_or_else(|| Error::format(sweep_dir.join(SWEEP_CSV), "no constant"))?;
    Ok(Some(Subject {
        method: Method::Constant,
        seed: None,
        config: sweep::constant_config(&sweep.config, best.stiffness(), episodes, EVAL_SEED),
        policy: None,
        policy_sha256: None,
    }))
}

/// What [`subjects`] found.
#[derive(Debug, Clone)]
pub struct Subjects {
    /// The subjects, learners by seed, then fuzzy, then the constant.
    pub list: Vec<Subject>,
    /// The best constant's stiffness, when the folder has a finished sweep.
    pub constant: Option<[f64; 3]>,
    /// Methods left out, with why.
    pub missing: Vec<String>,
}

/// Refuse subjects whose task or physics differ: they would not share their start poses,
/// nor the conditions around them.
fn check_same_physics(subjects: &[Subject]) -> Result<()> {
    let Some(first) = subjects.first() else { return Ok(()) };
    let env = first.config.env_config();
    for s in subjects {
        if s.config.env_config() != env || s.config.run.seed != first.config.run.seed {
            let name = |s: &Subject| match s.seed {
                Some(k) => format!("{} seed {k}", s.method.name()),
                None => s.method.name().to_string(),
            };
            return Err(Error::refused(
                format!(
                    "{} and {} ran under another task or physics (or evaluation seed): the \
                     robustness table compares methods on the same conditions only (reproduce \
                     the folder again, or remove the stale runs)",
                    name(first),
                    name(s)
                ),
                None,
            ));
        }
    }
    Ok(())
}

/// Whether `dir` holds the finished evaluation of `cfg` and `subject`'s policy: an intact
/// manifest of an evaluation of that policy, the same configuration and the same
/// [`POLICY_SOURCE`].
fn evaluation_finished(dir: &Path, cfg: &ExperimentConfig, subject: &Subject) -> bool {
    let Trust::Intact(m) = manifest::trust(dir) else { return false };
    let intact = m.kind == FolderKind::Evaluation && m.policy_sha256 == subject.policy_sha256;
    let same_config = std::fs::read_to_string(dir.join(CONFIG))
        .ok()
        .and_then(|t| toml::from_str::<ExperimentConfig>(&t).ok())
        .is_some_and(|written| written == *cfg);
    let same_policy = match subject.policy.as_ref().map(|(_, s)| s.as_str()) {
        Some(s) => std::fs::read_to_string(dir.join(POLICY_SOURCE)).is_ok_and(|t| t.trim() == s),
        None => true,
    };
    intact && same_config && same_policy
}

/// Run one evaluation of `subject` under `cfg`.
fn evaluate(cfg: &ExperimentConfig, subject: &Subject) -> Result<Vec<EpisodeRecord>> {
    let result = match &subject.policy {
        Some((policy, _)) => evaluate_policy(cfg, policy, &mut |_, _| {})?,
        None => run(cfg, &mut |_, _| {})?,
    };
    Ok(result.episodes)
}

/// Write one evaluation folder: `config.toml`, `episodes.csv`, `policy.txt`, then the
/// `DONE` manifest.
fn write_evaluation(
    dir: &Path,
    cfg: &ExperimentConfig,
    subject: &Subject,
    episodes: &[EpisodeRecord],
) -> Result<()> {
    // An evaluation of another configuration or policy there (an earlier pass's) stays
    // whole until this one is; files pegrl does not write there are refused, not removed.
    let claimed = claim_beside(dir, FolderKind::Evaluation, true, None)?;
    let out = claimed.dir();
    write_atomic(&out.join(CONFIG), cfg.to_toml().as_bytes())?;
    write_episodes(&out.join(EPISODES), episodes)?;
    if let Some((_, source)) = &subject.policy {
        write_atomic(&out.join(POLICY_SOURCE), format!("{source}\n").as_bytes())?;
    }
    manifest::write(out, FolderKind::Evaluation, subject.policy_sha256.clone())?;
    claimed.commit()
}

/// The number of evaluations a pass over `dir` involves (finished ones included), for a
/// progress bar; 0 when the folder has nothing to evaluate.
pub fn count(opts: &RobustnessOptions) -> Result<usize> {
    Ok(subjects(&opts.dir, opts.episodes)?.list.len() * CONDITIONS.len())
}

/// One evaluation to do: a condition, a subject, its configuration there, and the earlier
/// work item with the same configuration, if any.
struct Work {
    condition: usize,
    subject: usize,
    config: ExperimentConfig,
    same_as: Option<usize>,
}

/// The subjects of `opts.dir`, checked before anything is written.
fn checked_subjects(opts: &RobustnessOptions) -> Result<Subjects> {
    if !(1..=MAX_EPISODES).contains(&opts.episodes) {
        return Err(Error::argument(
            "episodes",
            format!("must be in [1, {MAX_EPISODES}], got {}", opts.episodes),
        ));
    }
    if !opts.dir.is_dir() {
        return Err(Error::io(
            &opts.dir,
            // The words of every command that reads a reproduction folder (`compare`, …).
            std::io::Error::new(std::io::ErrorKind::NotFound, "no such reproduction folder"),
        ));
    }
    let subjects = subjects(&opts.dir, opts.episodes)?;
    if subjects.list.is_empty() {
        return Err(Error::refused(
            format!(
                "{} holds no finished sarsa, ddpg or fuzzy run and no sweep: nothing to evaluate \
                 ({})",
                opts.dir.display(),
                subjects.missing.join("; ")
            ),
            None,
        ));
    }
    check_same_physics(&subjects.list)?;
    Ok(subjects)
}

/// Every subject under every condition. A training level (tilt 5–10°, μ 0.3, no bias,
/// 3 mm) is the training condition itself: it is evaluated once and written to each of its
/// folders.
fn work_list(subjects: &[Subject]) -> Result<Vec<Work>> {
    let mut work: Vec<Work> = Vec::with_capacity(subjects.len() * CONDITIONS.len());
    for (c, condition) in CONDITIONS.iter().enumerate() {
        for (s, subject) in subjects.iter().enumerate() {
            let cfg = condition.apply(&subject.config);
            cfg.validate(&format!("<robustness {}>", condition.key()))?;
            let same = work.iter().position(|w| w.subject == s && w.config == cfg);
            work.push(Work { condition: c, subject: s, config: cfg, same_as: same });
        }
    }
    Ok(work)
}

/// Evaluate every subject of `opts.dir` under every condition, in parallel, skipping the
/// finished evaluations. `progress` is called once per evaluation, finished or run, from
/// worker threads. Every input is checked before `DIR/robustness/` is touched.
pub fn robustness(opts: &RobustnessOptions, progress: &(dyn Fn() + Sync)) -> Result<RobustnessRun> {
    let Subjects { list: subjects, constant, missing } = checked_subjects(opts)?;
    let work = work_list(&subjects)?;
    let out = opts.dir.join(ROBUSTNESS_DIR);
    crate::io::prepare_out_dir(&out)?;
    let ran = AtomicUsize::new(0);
    let dir_of = |w: &Work| subjects[w.subject].dir(&out, &CONDITIONS[w.condition]);
    let finished = |w: &Work| evaluation_finished(&dir_of(w), &w.config, &subjects[w.subject]);
    // Files of others in a folder to redo stop the pass before any evaluation runs, not
    // half-way through it.
    for w in work.iter().filter(|w| !finished(w)) {
        crate::store::claim::refuse_foreign(&dir_of(w), FolderKind::Evaluation)?;
    }
    let unique: Vec<Option<Vec<EpisodeRecord>>> = work
        .par_iter()
        .map(|w| {
            if w.same_as.is_some() {
                return Ok(None);
            }
            let dir = dir_of(w);
            let episodes = if finished(w) {
                read_episodes(&dir.join(EPISODES))?
            } else {
                ran.fetch_add(1, Ordering::Relaxed);
                let subject = &subjects[w.subject];
                let episodes = evaluate(&w.config, subject)?;
                write_evaluation(&dir, &w.config, subject, &episodes)?;
                episodes
            };
            progress();
            Ok(Some(episodes))
        })
        .collect::<Result<_>>()?;
    let mut evaluations: Vec<Evaluation> = Vec::with_capacity(work.len());
    for (w, episodes) in work.iter().zip(unique) {
        let subject = &subjects[w.subject];
        let episodes = match (w.same_as, episodes) {
            (None, Some(episodes)) => episodes,
            (same, _) => {
                let i = same.expect("evaluated above, or the same as an earlier one");
                let episodes = evaluations[i].episodes.clone();
                if !finished(w) {
                    write_evaluation(&dir_of(w), &w.config, subject, &episodes)?;
                }
                progress();
                episodes
            }
        };
        evaluations.push(Evaluation {
            condition: w.condition,
            method: subject.method,
            seed: subject.seed,
            episodes,
            training: CONDITIONS[w.condition].inside_training(&subject.config),
        });
    }
    Ok(RobustnessRun { evaluations, ran: ran.into_inner(), constant, missing })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_unique_and_round_trip() {
        let keys = Condition::keys();
        let mut unique = keys.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), keys.len());
        for key in &keys {
            assert_eq!(&Condition::of_key(key).unwrap().key(), key);
        }
        assert_eq!(CONDITIONS[3].key(), "tilt_10_15");
        assert_eq!(CONDITIONS[6].key(), "offset_1.5_2");
    }

    /// The training level of each factor leaves the defaults as they are, so the table's
    /// training rows are the runs' own evaluation.
    #[test]
    fn training_levels_are_the_defaults() {
        let base = ExperimentConfig::defaults(ExperimentKind::Sarsa);
        for c in CONDITIONS.iter().filter(|c| c.training && c.factor != Factor::Offset) {
            assert_eq!(c.apply(&base), base, "{}", c.key());
        }
        for c in CONDITIONS.iter().filter(|c| !c.training) {
            assert_ne!(c.apply(&base), base, "{}", c.key());
            c.apply(&base).validate("<test>").unwrap();
        }
        for c in &CONDITIONS {
            assert_eq!(c.inside_training(&base), c.training, "{}", c.key());
        }
    }

    /// Under the 1 mm overlay the training levels move: the 1 mm clearance is training, the
    /// 3 mm one and the offsets past 0.5 mm are not.
    #[test]
    fn training_levels_follow_an_overlay() {
        let mut base = ExperimentConfig::defaults(ExperimentKind::Sarsa);
        base.geometry.hole_diameter_mm = 11.0;
        base.task.offset_mm = [0.0, 0.5];
        let training: Vec<String> = CONDITIONS
            .iter()
            .filter(|c| c.factor != Factor::Training && c.inside_training(&base))
            .map(Condition::key)
            .collect();
        assert_eq!(training, ["tilt_5_10", "friction_0.3", "bias_0", "clearance_1"]);
    }
}
