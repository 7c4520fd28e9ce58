//! Where everything is: every file and folder name pegrl writes, the paths built from them,
//! and the files of each kind of folder ([`FolderKind`]), so that no other module spells a
//! name or builds a `seed-<k>` path. docs/run-folders.md describes the layout.
//!
//! This module imports nothing of the crate but the experiments' names. Reading the folders
//! it names is [`crate::store::scan`]'s: the one walk over finished run folders, with the one
//! rule of which of them are trusted.

use crate::config::kind::ExperimentKind;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A run folder's resolved configuration; also the sweep's, and every evaluation's.
pub const CONFIG: &str = "config.toml";
/// One row per episode.
pub const EPISODES: &str = "episodes.csv";
/// One row per adjustment step.
pub const STEPS: &str = "steps.csv";
/// One row per inner cycle of the episode `pegrl run --trace-episode` traced.
pub const TRACE: &str = "trace.csv";
/// Stem of the figure of the traced episode (`trace.png`, `trace.svg`).
pub const TRACE_FIGURE: &str = "trace";
/// Stem of the paper-style figure of a run or evaluation (`figure.png`, `figure.svg`).
pub const FIGURE_STEM: &str = "figure";
/// Written last, the manifest of the folder ([`crate::store::manifest`]): its presence
/// marks a finished folder.
pub const DONE: &str = "DONE";
/// The evaluation of a run's saved policy, itself a run folder inside the run folder.
pub const EVAL_DIR: &str = "eval";
/// A saved SARSA Q-table (position and sarsa runs).
pub const QTABLE_FILE: &str = "policy.qtable";
/// A saved DDPG actor.
pub const ACTOR_FILE: &str = crate::agents::ddpg::ACTOR_FILE;
/// What a run folder written by another tool (`pegrl.RunRecorder`) may hold to name its
/// method in Table 3; one of a run folder's files, so its manifest covers it.
pub const METHOD_FILE: &str = "method.toml";
/// Stem of the "what was learned" figure of an evaluation (`schedule.png`, `.svg`).
pub const SCHEDULE_FIGURE: &str = "schedule";
/// Names the evaluated policy file and its content hash in a robustness evaluation folder.
pub const POLICY_SOURCE: &str = "policy.txt";

/// The side-view animation of one episode (`pegrl animate`).
pub const ANIMATION_GIF: &str = "animation.gif";
/// One frame of the animation as a still (`pegrl animate --frame`).
pub const ANIMATION_FRAME: &str = "frame.png";

/// The sweep's table.
pub const SWEEP_CSV: &str = "sweep.csv";
/// The sweep's best constants, chosen on its own starts, scored on the held-out evaluation
/// starts ([`crate::experiment::sweep::held_out`]).
pub const HELD_OUT_CSV: &str = "held_out.csv";
/// The rows of the constants an unfinished sweep has finished, rewritten atomically as each
/// finishes and removed once `sweep.csv` is whole: what an interrupted sweep resumes from
/// ([`crate::experiment::sweep::run_sweep`]).
pub const SWEEP_PARTIAL: &str = "sweep.partial.csv";
/// What the rows of [`SWEEP_PARTIAL`] depend on besides the configuration (the machine's
/// `Depends` and the pegrl version), written before the first row: rows of another
/// machine or build are never resumed and mixed with this one's.
pub const SWEEP_PARTIAL_DEPENDS: &str = "sweep.partial.toml";
/// Stem of the sweep's heat map (`sweep.png`, `sweep.svg`).
pub const SWEEP_FIGURE: &str = "sweep";

/// The calibration series behind Fig. 11.
pub const CALIBRATION_CSV: &str = "calibration.csv";
/// Stem of the gravity-compensation figure, Fig. 11.
pub const FIG11_STEM: &str = "fig11-gravity-compensation";

/// A reproduction's job list, written when it starts.
pub const RECORD_FILE: &str = "reproduction.toml";
/// The reproduction's constant-stiffness sweep.
pub const SWEEP_DIR: &str = "sweep";
/// The parts of the sweep that the shards of a sharded reproduction run, one sub-folder
/// `<I>-of-<N>` per shard ([`sweep_part_dir`]).
pub const SWEEP_SHARDS_DIR: &str = "sweep-shards";
/// The reproduction's aggregate figures.
pub const FIGURES_DIR: &str = "figures";
/// Table 3 as Markdown.
pub const TABLE3_MD: &str = "table3.md";
/// Table 3 as CSV.
pub const TABLE3_CSV: &str = "table3.csv";

/// The robustness evaluations and table inside a reproduction folder.
pub const ROBUSTNESS_DIR: &str = "robustness";
/// The robustness table.
pub const ROBUSTNESS_CSV: &str = "robustness.csv";
/// The robustness table and the verdicts on the paper's claims, as Markdown.
pub const ROBUSTNESS_MD: &str = "robustness.md";
/// Stem of the robustness figure (`robustness.png`, `.svg`).
pub const ROBUSTNESS_FIGURE: &str = "robustness";

/// Where results go unless told otherwise.
pub const RUNS_DIR: &str = "runs";
/// The default reproduction folder, which `check` also reuses when it holds what it would
/// run.
pub const REPRODUCE_DIR: &str = "runs/reproduce";
/// The reproduction folder of `check` when it runs one itself.
pub const CHECK_DIR: &str = "runs/check";
/// The default folder of a sweep.
pub const SWEEP_OUT_DIR: &str = "runs/sweep";
/// The default folder of a calibration.
pub const CALIBRATION_OUT_DIR: &str = "runs/calibration";
/// Where `pegrl animate` writes unless told otherwise ([`default_animation_dir`]).
pub const ANIMATION_OUT_DIR: &str = "runs/animation";

/// The name of the folder of seed `seed`: `seed-<seed>`.
pub fn seed_folder(seed: u64) -> String {
    format!("seed-{seed}")
}

/// The seed a folder name `seed-<k>` names, `None` for any other name.
pub fn seed_of_folder(name: &str) -> Option<u64> {
    name.strip_prefix("seed-")?.parse().ok()
}

/// The run folder of `kind` and `seed` inside a reproduction folder `dir`:
/// `dir/<experiment>/seed-<seed>`.
pub fn run_dir(dir: &Path, kind: ExperimentKind, seed: u64) -> PathBuf {
    dir.join(kind.name()).join(seed_folder(seed))
}

/// The default folder of a single run: `runs/<experiment>/seed-<seed>`.
pub fn default_run_dir(kind: ExperimentKind, seed: u64) -> PathBuf {
    run_dir(Path::new(RUNS_DIR), kind, seed)
}

/// The default folder of the animation of episode `episode` (from 1) of `kind` under run
/// seed `seed`: `runs/animation/<experiment>-seed-<seed>-episode-<episode>`.
pub fn default_animation_dir(kind: ExperimentKind, seed: u64, episode: usize) -> PathBuf {
    Path::new(ANIMATION_OUT_DIR).join(format!(
        "{}-{}-episode-{episode}",
        kind.name(),
        seed_folder(seed)
    ))
}

/// The folder of the part of the sweep that shard `index` of `count` runs.
pub fn sweep_part_dir(out: &Path, index: usize, count: usize) -> PathBuf {
    out.join(SWEEP_SHARDS_DIR).join(format!("{index}-of-{count}"))
}

/// `<stem>.png` and `<stem>.svg`, the two files of every figure.
pub fn figure_files(stem: &str) -> [String; 2] {
    [format!("{stem}.png"), format!("{stem}.svg")]
}

/// What a folder holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FolderKind {
    /// A training run (`pegrl run`, a job of `pegrl reproduce`).
    Run,
    /// The evaluation of a saved policy (`pegrl eval`, a run's `eval/`, each evaluation of
    /// the robustness table).
    Evaluation,
    /// A constant-stiffness sweep, or a shard's part of one.
    Sweep,
    /// A gravity-compensation calibration (`pegrl calibrate`).
    Calibration,
    /// The robustness table of a reproduction (`DIR/robustness/`; its evaluation folders
    /// are [`FolderKind::Evaluation`]s of their own).
    Robustness,
    /// The side-view animation of one episode (`pegrl animate`).
    Animation,
}

impl FolderKind {
    /// The folder's contents in a message.
    pub fn what(self) -> &'static str {
        match self {
            FolderKind::Run => "training run",
            FolderKind::Evaluation => "evaluation",
            FolderKind::Sweep => "constant-stiffness sweep",
            FolderKind::Calibration => "calibration",
            FolderKind::Robustness => "robustness table",
            FolderKind::Animation => "animation",
        }
    }

    /// The names of the files pegrl writes in a folder of this kind, `DONE` included.
    pub fn files(self) -> Vec<String> {
        let names: Vec<String> = match self {
            FolderKind::Run => {
                let mut names = vec![CONFIG.into(), EPISODES.into(), STEPS.into()];
                names.extend(figure_files(FIGURE_STEM));
                names.extend([QTABLE_FILE.into(), ACTOR_FILE.into()]);
                names.push(TRACE.into());
                names.extend(figure_files(TRACE_FIGURE));
                // pegrl.RunRecorder's label for Table 3: listed so that its manifest covers
                // the label, and a label added after the folder finished is caught.
                names.push(METHOD_FILE.into());
                names
            }
            FolderKind::Evaluation => {
                let mut names = vec![CONFIG.into(), EPISODES.into(), STEPS.into()];
                names.extend(figure_files(FIGURE_STEM));
                names.extend(figure_files(SCHEDULE_FIGURE));
                names.push(POLICY_SOURCE.into());
                names
            }
            FolderKind::Sweep => {
                let mut names = vec![
                    CONFIG.into(),
                    SWEEP_CSV.into(),
                    SWEEP_PARTIAL.into(),
                    SWEEP_PARTIAL_DEPENDS.into(),
                    HELD_OUT_CSV.into(),
                ];
                names.extend(figure_files(SWEEP_FIGURE));
                names
            }
            FolderKind::Calibration => {
                let mut names = vec![CALIBRATION_CSV.into()];
                names.extend(figure_files(FIG11_STEM));
                names
            }
            FolderKind::Robustness => {
                let mut names = vec![ROBUSTNESS_CSV.into(), ROBUSTNESS_MD.into()];
                names.extend(figure_files(ROBUSTNESS_FIGURE));
                names
            }
            FolderKind::Animation => {
                vec![CONFIG.into(), ANIMATION_GIF.into(), ANIMATION_FRAME.into()]
            }
        };
        names.into_iter().chain([DONE.to_string()]).collect()
    }

    /// Whether pegrl writes a file of this name in a folder of this kind.
    pub fn owns(self, name: &str) -> bool {
        self.files().iter().any(|f| f == name)
    }

    /// Whether pegrl writes a sub-folder of this name in a folder of this kind: a run's
    /// `eval/`, and every folder of a robustness table (its evaluations, one folder per
    /// condition and method, docs/run-folders.md). Each holds
    /// its own manifest.
    pub fn holds_folder(self, name: &str) -> bool {
        match self {
            FolderKind::Robustness => true,
            kind => kind.sub_folder().is_some_and(|(sub, _)| sub == name),
        }
    }

    /// The sub-folder pegrl writes inside a folder of this kind, and its kind.
    pub fn sub_folder(self) -> Option<(&'static str, FolderKind)> {
        match self {
            FolderKind::Run => Some((EVAL_DIR, FolderKind::Evaluation)),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_folders_round_trip_and_other_names_name_no_seed() {
        assert_eq!(seed_of_folder(&seed_folder(17)), Some(17));
        for other in ["seed-", "seed-x", "seed_1", "eval", "seed--1"] {
            assert_eq!(seed_of_folder(other), None, "{other}");
        }
        assert_eq!(
            run_dir(Path::new("r"), ExperimentKind::Ddpg, 3),
            Path::new("r").join("ddpg").join("seed-3")
        );
    }

    /// The lists docs/run-folders.md gives, from the constants.
    #[test]
    fn every_kind_lists_its_files_and_done() {
        assert_eq!(
            FolderKind::Evaluation.files(),
            [
                "config.toml",
                "episodes.csv",
                "steps.csv",
                "figure.png",
                "figure.svg",
                "schedule.png",
                "schedule.svg",
                "policy.txt",
                "DONE"
            ]
        );
        assert!(FolderKind::Run.owns("actor.txt") && !FolderKind::Run.owns("policy.txt"));
        assert!(FolderKind::Run.owns("method.toml") && !FolderKind::Evaluation.owns("method.toml"));
        for trace in ["trace.csv", "trace.png", "trace.svg"] {
            assert!(FolderKind::Run.owns(trace) && !FolderKind::Evaluation.owns(trace), "{trace}");
        }
        assert_eq!(
            FolderKind::Robustness.files(),
            ["robustness.csv", "robustness.md", "robustness.png", "robustness.svg", "DONE"]
        );
        assert_eq!(FolderKind::Calibration.files()[1], "fig11-gravity-compensation.png");
    }
}
