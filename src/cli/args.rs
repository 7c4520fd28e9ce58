//! The command line: every command's arguments, the groups several of them share
//! (flattened), and the parsers of the values clap does not know. Each flag's range is the
//! library's own constant, so that the command line and the library refuse the same values.

use crate::cli::threads::MAX_THREADS;
use clap::{Args, CommandFactory, Parser, Subcommand};
use pegrl::config::kind::ExperimentKind;
use pegrl::config::{EVAL_EPISODES, MAX_EPISODES, MAX_SEED, SELECTION_EPISODES, SELECTION_SEED};
use pegrl::env::render::SIZE_RANGE;
use pegrl::experiment::animation::DELAY_RANGE_MS;
use pegrl::experiment::reproduce::MAX_SEEDS;
use pegrl::experiment::shard::Shard;
use pegrl::store::layout::REPRODUCE_DIR;
use std::collections::BTreeSet;
use std::ffi::OsString;
use std::path::PathBuf;
use std::str::FromStr;

/// The largest value of an episode-count flag.
const EPISODES: u64 = MAX_EPISODES as u64;
/// The largest value of a seed-count flag.
const SEEDS: u64 = MAX_SEEDS as u64;
/// The largest multiple of the paper's budget `pegrl budget` runs (its library's bound).
const MAX_MULTIPLE: u64 = 100;

/// The parser of a whole-number flag in `lo..=hi` (no upper end when `hi` is `None`).
///
/// The text is read as a wider signed number than the flag's type, so that `-1`, `1.5` or
/// `1e9` is refused with the range it missed, not as "invalid digit" (a `-1` reaches it
/// through [`attach_negative_values`]).
fn whole<T: TryFrom<u64> + Clone + Send + Sync + 'static>(
    lo: u64,
    hi: Option<u64>,
) -> impl Fn(&str) -> std::result::Result<T, String> + Clone + Send + Sync + 'static {
    move |text: &str| {
        let allowed = match hi {
            Some(hi) => format!("expected a whole number in {lo}..={hi}"),
            None => format!("expected a whole number ≥ {lo}"),
        };
        let value = text.trim().parse::<i128>().ok();
        let inside =
            value.filter(|&v| v >= i128::from(lo) && hi.is_none_or(|hi| v <= i128::from(hi)));
        inside.and_then(|v| u64::try_from(v).ok()).and_then(|v| T::try_from(v).ok()).ok_or(allowed)
    }
}

/// `args` with every value that starts as a negative number does (`-1`, `-0.5..1`,
/// `-1,1,1`, `-1/3`) attached to the option before it (`--seed=-1`), when that option
/// takes a value.
///
/// clap takes a word after an option for an unknown short flag when it starts with `-`,
/// so `--seed -1` said "unexpected argument '-1'" instead of the seed's range. Attached, it
/// reaches the option's parser, which refuses it by range. This covers every option of
/// every command at once; clap's per-argument `allow_hyphen_values` would also swallow a
/// forgotten value's next flag (`--stiffness --out x` read `--out` as the stiffness).
pub(crate) fn attach_negative_values(args: impl IntoIterator<Item = OsString>) -> Vec<OsString> {
    let takes_value = options_with_values();
    let mut out: Vec<OsString> = Vec::new();
    let mut escaped = false;
    for arg in args {
        let negative = arg.to_str().is_some_and(|t| {
            t.strip_prefix('-')
                .is_some_and(|r| r.starts_with(|c: char| c.is_ascii_digit() || c == '.'))
        });
        let option =
            out.last().and_then(|prev| prev.to_str()).and_then(|prev| prev.strip_prefix("--"));
        if !escaped
            && negative
            && let Some(name) = option
            && takes_value.contains(name)
        {
            let joined = format!("--{name}={}", arg.to_string_lossy());
            *out.last_mut().expect("an option precedes the value") = joined.into();
            continue;
        }
        escaped |= arg == "--";
        out.push(arg);
    }
    out
}

/// The long names of the options that take a value, in any command: no option is a value
/// option in one command and a switch in another, so one set serves every command.
fn options_with_values() -> BTreeSet<String> {
    fn walk(cmd: &clap::Command, names: &mut BTreeSet<String>) {
        for arg in cmd.get_arguments() {
            if let Some(long) = arg.get_long()
                && arg.get_action().takes_values()
            {
                names.insert(long.to_string());
            }
        }
        for sub in cmd.get_subcommands() {
            walk(sub, names);
        }
    }
    let mut names = BTreeSet::new();
    walk(&Cli::command(), &mut names);
    names
}

#[derive(Parser)]
#[command(
    name = "pegrl",
    version,
    about = "Peg-in-hole insertion with variable admittance control and reinforcement learning (Li, Yuan & Niu 2022)"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
    /// Worker threads of sweep, reproduce, robustness and check.
    ///
    /// Worker threads of the parallel work of sweep, reproduce, robustness and check
    /// (default: SLURM_CPUS_PER_TASK if set, else the CPUs this process may use); the
    /// other commands run on one thread and read neither.
    #[arg(long, global = true, value_parser = whole::<u64>(1, Some(MAX_THREADS)))]
    pub(crate) threads: Option<u64>,
    /// Say how many worker threads a parallel command runs.
    ///
    /// Say on stderr how many worker threads a parallel command runs, and where that
    /// number came from.
    #[arg(long, short, global = true)]
    pub(crate) verbose: bool,
}

#[derive(Subcommand)]
pub(crate) enum Command {
    /// Run one experiment and record it.
    ///
    /// Run one experiment into runs/<experiment>/seed-<seed>/ (or --out).
    Run(RunArgs),
    /// Evaluate a saved policy greedily, learning nothing.
    ///
    /// Run a saved policy greedily, without learning, possibly under another start
    /// distribution, into eval/ beside the policy (or --out), under the config.toml beside
    /// it (or --config). An evaluation already there is replaced only when it is of the
    /// same policy and configuration; anything else needs --force, and a training run is
    /// always refused.
    Eval(EvalArgs),
    /// Identify payload and sensor bias (paper Fig. 11).
    ///
    /// Identify payload and sensor bias (gravity compensation, paper Fig. 11), into
    /// runs/calibration/ (or --out).
    Calibrate(CalibrateArgs),
    /// Every constant stiffness of a grid: the baseline of the learners.
    ///
    /// Every constant stiffness (K1, K2, K3) on a grid, compared on the selection starts;
    /// its best two scored on the held-out start poses of `pegrl eval`: the honest baseline
    /// of every learned stiffness, into runs/sweep/ (or --out).
    Sweep(SweepArgs),
    /// Every experiment for N seeds, the sweep, figures and tables.
    ///
    /// Every experiment for N seeds, in parallel; the sweep, aggregate figures, Table 3 and
    /// the robustness table. --config is laid over every experiment's defaults, so it must
    /// not set run.experiment.
    Reproduce(ReproduceArgs),
    /// Table 3 and the figures of a sharded reproduction.
    ///
    /// Table 3 and the aggregate figures of a sharded reproduction, once every shard has
    /// finished; runs nothing, and refuses, naming them, while jobs are missing.
    Merge(FolderArg),
    /// Every method under shifted starts and physics; the claims judged.
    ///
    /// Every saved policy, fuzzy and the sweep's best constant under shifted starts and
    /// physics, one factor at a time: the robustness table, the paper's claims, a figure.
    Robustness(RobustnessArgs),
    /// Table 3 of a reproduction beside the paper's rows.
    ///
    /// Table 3 from a reproduction folder, beside the paper's rows: printed (compact on a
    /// terminal, else Markdown), then written to table3.md (with all its notes) and
    /// table3.csv in the folder.
    Compare(FolderArg),
    /// SARSA and DDPG at the paper's budgets beside the best constant.
    ///
    /// SARSA and DDPG at the paper's budgets and multiples of them, each saved policy beside
    /// the best constant of a reproduction's sweep: the budget curves, table and figure.
    Budget(BudgetArgs),
    /// Regression guard: reproduce with fixed seeds, check the bounds.
    ///
    /// Regression guard: reproduce with fixed seeds and check every metric's bounds
    /// (--config is laid over every experiment's defaults).
    Check(CheckArgs),
    /// Print the resolved configuration of an experiment.
    ///
    /// Print the resolved configuration of an experiment: the built-in defaults, or
    /// `--config` laid over them (`experiments/defaults.toml` is this output for constant).
    Config(ConfigArgs),
    /// Draw one episode as an animated GIF of the side view.
    ///
    /// Draw one episode as an animated GIF of the side view, one frame per adjustment step,
    /// into runs/animation/<experiment>-seed-<seed>-episode-<K>/ (or --out): episode K of
    /// `pegrl run constant|fuzzy`, or of `pegrl eval` of a saved policy, step for step.
    Animate(AnimateArgs),
    /// Write the contact scene as a MuJoCo model, for the cross-check.
    ///
    /// Write the contact scene (peg, wall staves, floor, friction, stiffness) as a MuJoCo
    /// model in metres, and with --poses pegrl's contact points at those poses: the
    /// cross-check of python/crosscheck/.
    Scene(SceneArgs),
}

#[derive(Args)]
pub(crate) struct SceneArgs {
    /// The MJCF file to write.
    #[arg(long, value_name = "FILE")]
    pub(crate) mjcf: PathBuf,
    /// Poses to evaluate: CSV with the header tip_x_mm,tip_y_mm,tip_z_mm,qw,qx,qy,qz (the
    /// tip in the hole frame, the rotation from the peg's frame to the hole's).
    #[arg(long, value_name = "FILE", requires = "contacts")]
    pub(crate) poses: Option<PathBuf>,
    /// Where to write pegrl's contact points at --poses (CSV, one row per point).
    #[arg(long, value_name = "FILE", requires = "poses")]
    pub(crate) contacts: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) overlay: OverlayArg,
    /// Replace the files if they exist.
    #[arg(long)]
    pub(crate) force: bool,
}

/// The experiment file of a command.
#[derive(Args)]
pub(crate) struct OverlayArg {
    /// Experiment file laid over the built-in defaults: only the fields it changes.
    #[arg(long)]
    pub(crate) config: Option<PathBuf>,
}

/// The output folder of a command that writes one folder, and whether to replace it.
#[derive(Args)]
pub(crate) struct OutputArgs {
    /// Output folder (default: the command's own, named above).
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Replace what pegrl wrote in the folder (those files only: any other file there is
    /// refused, never removed).
    #[arg(long)]
    pub(crate) force: bool,
}

/// The episodes of each evaluation of a command that evaluates on the held-out starts.
#[derive(Args)]
pub(crate) struct EvaluationEpisodes {
    /// Episodes of each evaluation (of the policy, of each constant, of each method and
    /// level), from the evaluation seed.
    #[arg(long, default_value_t = EVAL_EPISODES as u64, value_parser = whole::<u64>(1, Some(EPISODES)))]
    pub(crate) episodes: u64,
}

/// The reproduction folder a command reads.
#[derive(Args)]
pub(crate) struct FolderArg {
    /// Reproduction folder.
    #[arg(default_value = REPRODUCE_DIR)]
    pub(crate) dir: PathBuf,
}

#[derive(Args)]
pub(crate) struct RunArgs {
    /// The experiment.
    #[arg(value_enum)]
    pub(crate) experiment: ExperimentKind,
    /// Number of episodes (default: the paper's figure, 30; ddpg 50).
    #[arg(long, value_parser = whole::<u64>(1, Some(EPISODES)))]
    pub(crate) episodes: Option<u64>,
    /// Seed of every random stream.
    #[arg(long, value_parser = whole::<u64>(0, Some(MAX_SEED)))]
    pub(crate) seed: Option<u64>,
    #[command(flatten)]
    pub(crate) overlay: OverlayArg,
    #[command(flatten)]
    pub(crate) output: OutputArgs,
    /// (constant only) The constant stiffness K1 (x, y), K2 (z), K3 (rotation), as DDPG's
    /// action, e.g. 4,1,0.1; each within continuous.stiffness_range.
    #[arg(long, value_name = "K1,K2,K3")]
    pub(crate) stiffness: Option<StiffnessList>,
    /// Record every inner cycle of episode N (from 1, at most --episodes) into trace.csv
    /// in the run folder, drawn in trace.png/.svg: the depth, the commanded and the robot's
    /// z, the forces and the robot's speed within each adjustment step. One row per cycle
    /// (4000 per simulated second at the default period T = 0.25 ms), so a long episode
    /// makes a large file.
    #[arg(long, value_name = "N", value_parser = whole::<u64>(1, Some(EPISODES)))]
    pub(crate) trace_episode: Option<u64>,
}

#[derive(Args)]
pub(crate) struct SweepArgs {
    /// The stiffness grid A, increasing; every (K1, K2, K3) in A³ is run (default: the
    /// configuration's discrete.stiffness_actions, the paper's {0.1, 1, 1.5, 2, 4}).
    #[arg(long, value_name = "K,K,…")]
    pub(crate) grid: Option<StiffnessList>,
    /// Episodes of each constant on the selection starts (its two best are scored on 100
    /// held-out episodes whatever this is).
    #[arg(long, default_value_t = SELECTION_EPISODES as u64, value_parser = whole::<u64>(1, Some(EPISODES)))]
    pub(crate) episodes: u64,
    /// Seed of the start poses and the sensor on which the constants are compared and the
    /// best chosen: the selection starts, held out from `pegrl eval`'s default evaluation
    /// (seed 1 000 000), on which the two best are then scored (held_out.csv).
    #[arg(long, value_parser = whole::<u64>(0, Some(MAX_SEED)), default_value_t = SELECTION_SEED)]
    pub(crate) seed: u64,
    #[command(flatten)]
    pub(crate) overlay: OverlayArg,
    #[command(flatten)]
    pub(crate) output: OutputArgs,
}

#[derive(Args)]
pub(crate) struct EvalArgs {
    /// policy.qtable (position, SARSA), actor.txt (DDPG), or a run folder holding one.
    #[arg(long)]
    pub(crate) policy: PathBuf,
    #[command(flatten)]
    pub(crate) episodes: EvaluationEpisodes,
    /// Seed of the evaluation's random streams (default: 1 000 000, the held-out start set
    /// of every default evaluation and of the sweep's held-out scores; no training seed
    /// reaches it).
    #[arg(long, value_parser = whole::<u64>(0, Some(MAX_SEED)))]
    pub(crate) seed: Option<u64>,
    /// Initial tilt range, degrees.
    #[arg(long, value_name = "A..B")]
    pub(crate) tilt_deg: Option<Range>,
    /// Initial lateral offset range, mm.
    #[arg(long, value_name = "A..B")]
    pub(crate) offset_mm: Option<Range>,
    // The file defaults to the config.toml beside the policy (the command's description).
    #[command(flatten)]
    pub(crate) overlay: OverlayArg,
    #[command(flatten)]
    pub(crate) output: OutputArgs,
}

#[derive(Args)]
pub(crate) struct CalibrateArgs {
    /// Seed of the calibration poses and the sensor noise.
    #[arg(long, value_parser = whole::<u64>(0, Some(MAX_SEED)), default_value_t = 1)]
    pub(crate) seed: u64,
    #[command(flatten)]
    pub(crate) overlay: OverlayArg,
    #[command(flatten)]
    pub(crate) output: OutputArgs,
}

#[derive(Args)]
pub(crate) struct ReproduceArgs {
    /// Number of seeds (1..=N).
    #[arg(long, default_value_t = 10, value_parser = whole::<u64>(1, Some(SEEDS)))]
    pub(crate) seeds: u64,
    /// Output folder.
    #[arg(long, default_value = REPRODUCE_DIR)]
    pub(crate) out: PathBuf,
    /// Run only shard I of N (1-based), e.g. 2/8, or `slurm` for the array task's
    /// (SLURM_ARRAY_TASK_ID of SLURM_ARRAY_TASK_COUNT); each shard runs 1/N of the sweep too.
    #[arg(long, value_name = "I/N|slurm")]
    pub(crate) shard: Option<Shard>,
    /// Episodes of every training run (default: each experiment's own); the evaluations and
    /// the sweep keep their 100 (for a quick run, add --no-sweep or --sweep-grid 1, and
    /// --no-robustness).
    #[arg(long, value_parser = whole::<u64>(1, Some(EPISODES)))]
    pub(crate) episodes: Option<u64>,
    // Laid over every experiment's defaults, so it must not set run.experiment.
    #[command(flatten)]
    pub(crate) overlay: OverlayArg,
    /// The constant-stiffness sweep's grid (default: discrete.stiffness_actions).
    #[arg(long, value_name = "K,K,…", conflicts_with = "no_sweep")]
    pub(crate) sweep_grid: Option<StiffnessList>,
    /// Run no constant-stiffness sweep (a finished sweep already in the folder still gives
    /// Table 3 its baseline rows).
    #[arg(long)]
    pub(crate) no_sweep: bool,
    /// Run no robustness table after the sweep (`pegrl robustness DIR` makes it later).
    #[arg(long)]
    pub(crate) no_robustness: bool,
}

#[derive(Args)]
pub(crate) struct BudgetArgs {
    /// Number of seeds at every budget (1..=N).
    #[arg(long, default_value_t = 10, value_parser = whole::<u64>(1, Some(SEEDS)))]
    pub(crate) seeds: u64,
    /// Multiples of each learner's paper budget (SARSA 30, DDPG 50 episodes), increasing.
    #[arg(long, value_name = "M,M,…", value_delimiter = ',', default_value = "1,3,10", value_parser = whole::<usize>(1, Some(MAX_MULTIPLE)))]
    pub(crate) multiples: Vec<usize>,
    /// Output folder: one reproduction per learner and budget, budget.csv, budget.md and
    /// the figure.
    #[arg(long, default_value = "runs/budget")]
    pub(crate) out: PathBuf,
    /// A finished reproduction whose sweep gives the best constants.
    #[arg(long, default_value = REPRODUCE_DIR)]
    pub(crate) baseline: PathBuf,
    // Laid over both learners' defaults, so it must not set run.experiment.
    #[command(flatten)]
    pub(crate) overlay: OverlayArg,
}

#[derive(Args)]
pub(crate) struct RobustnessArgs {
    #[command(flatten)]
    pub(crate) folder: FolderArg,
    #[command(flatten)]
    pub(crate) episodes: EvaluationEpisodes,
}

#[derive(Args)]
pub(crate) struct CheckArgs {
    /// Expectations file.
    #[arg(long, default_value = "experiments/expectations.toml")]
    pub(crate) expect: PathBuf,
    /// Reproduction folder, filled with what is missing, then checked (default: a finished
    /// runs/reproduce of the same configuration and seeds, reused as it is, else runs/check).
    #[arg(long)]
    pub(crate) dir: Option<PathBuf>,
    /// Seeds (default: the expectations file's).
    #[arg(long, value_parser = whole::<u64>(1, Some(SEEDS)))]
    pub(crate) seeds: Option<u64>,
    /// Check the folder as it is, without running what is missing or stale.
    #[arg(long)]
    pub(crate) reuse: bool,
    // Laid over every experiment's defaults (a broken `[sarsa] epsilon = 1.0` shows the
    // guard fail, in a --dir of its own).
    #[command(flatten)]
    pub(crate) overlay: OverlayArg,
}

#[derive(Args)]
pub(crate) struct ConfigArgs {
    /// The experiment (default: the file's run.experiment, else constant).
    #[arg(value_enum)]
    pub(crate) experiment: Option<ExperimentKind>,
    #[command(flatten)]
    pub(crate) overlay: OverlayArg,
    /// Write `experiments/defaults.toml`'s text (units header and all) instead of the bare
    /// configuration.
    #[arg(long)]
    pub(crate) reference: bool,
}

#[derive(Args)]
pub(crate) struct AnimateArgs {
    /// `constant` or `fuzzy`, or a saved policy: policy.qtable (position, sarsa),
    /// actor.txt (ddpg), or a run folder holding one (run greedily, as `pegrl eval`).
    #[arg(value_name = "EXPERIMENT|POLICY")]
    pub(crate) source: String,
    /// The episode drawn, from 1; the episodes before it are run undrawn, so that it is the
    /// run's (or the evaluation's) episode K.
    #[arg(long, default_value_t = 1, value_parser = whole::<u64>(1, Some(EPISODES)))]
    pub(crate) episode: u64,
    /// Run seed (default: the configuration's for an experiment; for a policy the held-out
    /// evaluation seed, as `pegrl eval`).
    #[arg(long, value_parser = whole::<u64>(0, Some(MAX_SEED)))]
    pub(crate) seed: Option<u64>,
    /// Frame size in px, each side in 160..=4096.
    #[arg(long, value_name = "WxH", default_value = "480x480")]
    pub(crate) size: Size,
    /// Time each frame is shown, ms (GIF counts in 10 ms).
    #[arg(long, default_value_t = 120, value_parser = whole::<u32>(DELAY_RANGE_MS.0.into(), Some(DELAY_RANGE_MS.1.into())))]
    pub(crate) delay_ms: u32,
    /// Also write the frame after adjustment step N (0: the start pose) as frame.png.
    #[arg(long, value_name = "N", value_parser = whole::<usize>(0, None))]
    pub(crate) frame: Option<usize>,
    // For a policy, the file defaults to the config.toml beside it.
    #[command(flatten)]
    pub(crate) overlay: OverlayArg,
    #[command(flatten)]
    pub(crate) output: OutputArgs,
}

/// A frame size `WxH` in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Size(pub(crate) u32, pub(crate) u32);

impl FromStr for Size {
    type Err = String;

    fn from_str(text: &str) -> std::result::Result<Self, String> {
        let (lo, hi) = SIZE_RANGE;
        let bad = || {
            format!("expected WxH in pixels, each side a whole number in {lo}..={hi}, e.g. 480x480")
        };
        let (w, h) = text.split_once('x').ok_or_else(bad)?;
        let side = |t: &str| t.trim().parse::<u32>().ok().filter(|v| (lo..=hi).contains(v));
        Ok(Size(side(w).ok_or_else(bad)?, side(h).ok_or_else(bad)?))
    }
}

/// A closed interval `A..B` of finite numbers with A ≤ B, as the range flags take it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Range {
    pub(crate) lo: f64,
    pub(crate) hi: f64,
}

impl FromStr for Range {
    type Err = String;

    fn from_str(text: &str) -> std::result::Result<Self, String> {
        let bad = || format!("expected A..B with finite numbers A ≤ B, e.g. 2..4, got `{text}`");
        let (a, b) = text.split_once("..").ok_or_else(bad)?;
        let lo: f64 = a.trim().parse().map_err(|_| bad())?;
        let hi: f64 = b.trim().parse().map_err(|_| bad())?;
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(bad());
        }
        Ok(Range { lo, hi })
    }
}

impl From<Range> for [f64; 2] {
    fn from(r: Range) -> Self {
        [r.lo, r.hi]
    }
}

/// A comma-separated list of stiffnesses, each a finite number > 0 (N/mm or N·m/rad).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct StiffnessList(pub(crate) Vec<f64>);

impl FromStr for StiffnessList {
    type Err = String;

    fn from_str(text: &str) -> std::result::Result<Self, String> {
        let values: Vec<f64> = text
            .split(',')
            .map(|p| {
                let p = p.trim();
                match p.parse::<f64>() {
                    Ok(k) if k.is_finite() && k > 0.0 => Ok(k),
                    _ => Err(format!("`{p}` is not a stiffness: expected a finite number > 0")),
                }
            })
            .collect::<std::result::Result<_, _>>()?;
        Ok(StiffnessList(values))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The class, not the instances: every option of every command that takes a value
    /// takes `-1` as one (and its parser then accepts or refuses it), none reads it as an
    /// unknown flag.
    #[test]
    fn every_option_with_a_value_of_every_command_takes_a_negative_one() {
        let required = |command: &str| -> Vec<&'static str> {
            match command {
                "run" => vec!["constant"],
                "eval" => vec!["--policy", "p"],
                "animate" => vec!["constant"],
                _ => vec![],
            }
        };
        let root = Cli::command();
        let mut checked = 0;
        for sub in root.get_subcommands() {
            let command = sub.get_name();
            for arg in sub.get_arguments().chain(root.get_arguments()) {
                let (Some(long), true) = (arg.get_long(), arg.get_action().takes_values()) else {
                    continue;
                };
                for value in ["-1", "-1..1", "-1,1,1", "-1/3", "-1x480"] {
                    let mut args: Vec<String> = vec!["pegrl".into(), command.into()];
                    args.extend(required(command).into_iter().map(String::from));
                    args.extend([format!("--{long}"), value.into()]);
                    let args = attach_negative_values(args.into_iter().map(OsString::from));
                    if let Err(e) = Cli::try_parse_from(&args) {
                        assert_ne!(
                            e.kind(),
                            clap::error::ErrorKind::UnknownArgument,
                            "{command} --{long} {value}: {e}"
                        );
                    }
                    checked += 1;
                }
            }
        }
        assert!(checked > 100, "{checked}");
    }

    #[test]
    fn negative_values_are_attached_only_to_options_that_take_a_value() {
        let attach = |args: &[&str]| -> Vec<String> {
            attach_negative_values(args.iter().map(OsString::from))
                .into_iter()
                .map(|a| a.into_string().unwrap())
                .collect()
        };
        assert_eq!(attach(&["pegrl", "run", "--seed", "-1"]), ["pegrl", "run", "--seed=-1"]);
        assert_eq!(attach(&["pegrl", "run", "--seed", "-.5"]), ["pegrl", "run", "--seed=-.5"]);
        // A switch takes no value, a word is no negative number, `--` ends the options.
        for args in [
            &["pegrl", "run", "--force", "-1"][..],
            &["pegrl", "run", "--seed", "-v"],
            &["pegrl", "run", "--", "--seed", "-1"],
            &["pegrl", "run", "--seed=1", "-1"],
        ] {
            assert_eq!(attach(args), args, "{args:?}");
        }
    }

    #[test]
    fn whole_numbers_are_refused_with_their_range() {
        let episodes = whole::<u64>(1, Some(10));
        assert_eq!(episodes("3"), Ok(3));
        assert_eq!(episodes(" 10 "), Ok(10));
        for bad in ["0", "11", "-1", "1.5", "1e3", "x", "", "99999999999999999999999999"] {
            assert_eq!(episodes(bad), Err("expected a whole number in 1..=10".into()), "{bad}");
        }
        let frame = whole::<usize>(0, None);
        assert_eq!(frame("0"), Ok(0));
        assert_eq!(frame("-1"), Err("expected a whole number ≥ 0".into()));
        // The type's own bound: a u32 flag refuses what u32 cannot hold.
        assert!(whole::<u32>(0, None)("4294967296").is_err());
    }

    #[test]
    fn ranges_parse_with_spaces_and_equal_ends() {
        assert_eq!("2..4".parse(), Ok(Range { lo: 2.0, hi: 4.0 }));
        assert_eq!(" -1.5 .. 0 ".parse(), Ok(Range { lo: -1.5, hi: 0.0 }));
        assert_eq!("3..3".parse(), Ok(Range { lo: 3.0, hi: 3.0 }));
    }

    #[test]
    fn bad_ranges_say_what_is_expected_and_echo_the_text() {
        for text in ["5", "4..2", "a..3", "1..", "..1", "nan..1", "1..inf", "1...2"] {
            let e = text.parse::<Range>().unwrap_err();
            assert!(e.contains("A..B") && e.contains("A ≤ B"), "{text}: {e}");
            assert!(e.contains(&format!("`{text}`")), "{text}: {e}");
        }
    }

    #[test]
    fn the_flags_reach_their_parsers() {
        let e = Cli::try_parse_from(["pegrl", "eval", "--policy", "p", "--offset-mm", "2..1"])
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("--offset-mm") && e.contains("`2..1`"), "{e}");
        let e = Cli::try_parse_from(["pegrl", "reproduce", "--shard", "4/3"])
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("--shard") && e.contains("1 ≤ I ≤ N"), "{e}");
        let e = Cli::try_parse_from(["pegrl", "run", "walk"]).err().unwrap().to_string();
        assert!(e.contains("walk") && e.contains("sarsa"), "{e}");
        assert!(Cli::try_parse_from(["pegrl", "reproduce", "--shard", "2/3"]).is_ok());
        let e = Cli::try_parse_from(["pegrl", "reproduce", "--seeds", "10001"])
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("--seeds") && e.contains("10000"), "{e}");
    }

    /// The flattened groups give every command that writes a folder the same --out and
    /// --force, and every command that reads an overlay the same --config.
    #[test]
    fn the_shared_groups_parse_alike_in_every_command() {
        for command in ["run constant", "sweep", "calibrate", "eval --policy p"] {
            let mut args: Vec<&str> = vec!["pegrl"];
            args.extend(command.split(' '));
            args.extend(["--out", "o", "--force", "--config", "c.toml"]);
            let cli = Cli::try_parse_from(&args).unwrap_or_else(|e| panic!("{command}: {e}"));
            let (output, overlay) = match cli.command {
                Command::Run(a) => (a.output, a.overlay),
                Command::Sweep(a) => (a.output, a.overlay),
                Command::Calibrate(a) => (a.output, a.overlay),
                Command::Eval(a) => (a.output, a.overlay),
                _ => unreachable!("only commands with an output folder are listed"),
            };
            assert_eq!(output.out, Some(PathBuf::from("o")), "{command}");
            assert!(output.force, "{command}");
            assert_eq!(overlay.config, Some(PathBuf::from("c.toml")), "{command}");
        }
    }
}
