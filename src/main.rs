//! The `pegrl` command line: parse, dispatch to the library, report errors.

mod cli;

use clap::{Args, Parser, Subcommand};
use cli::output::{say, say_raw, tell};
use cli::progress::Progress;
use pegrl::error::{Error, Result};
use pegrl::experiment::manifest::{self, FolderKind};
use pegrl::experiment::reproduce::{ReproduceOptions, Shard};
use pegrl::experiment::{self, ExperimentKind, config_file};
use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::str::FromStr;

#[derive(Parser)]
#[command(
    name = "pegrl",
    version,
    about = "Peg-in-hole insertion with variable admittance control and reinforcement learning (Li, Yuan & Niu 2022)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Worker threads of the parallel work of sweep, reproduce, robustness and check
    /// (default: SLURM_CPUS_PER_TASK if set, else the CPUs this process may use); the
    /// other commands run on one thread and read neither.
    #[arg(long, global = true, value_parser = clap::value_parser!(u64).range(1..=4096))]
    threads: Option<u64>,
    /// Say on stderr how many worker threads a parallel command runs, and where that
    /// number came from.
    #[arg(long, short, global = true)]
    verbose: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Run one experiment.
    Run(RunArgs),
    /// Run a saved policy greedily, without learning, possibly under another start distribution.
    Eval(EvalArgs),
    /// Identify payload and sensor bias (gravity compensation, paper Fig. 11).
    Calibrate(CalibrateArgs),
    /// Every constant stiffness (K1, K2, K3) on a grid, on the held-out start poses of
    /// `pegrl eval`: the honest baseline of every learned stiffness.
    Sweep(SweepArgs),
    /// Every experiment for N seeds, in parallel; the sweep, aggregate figures and Table 3.
    Reproduce(ReproduceArgs),
    /// Table 3 and the aggregate figures of a sharded reproduction, once every shard has
    /// finished; runs nothing, and refuses, naming them, while jobs are missing.
    Merge {
        /// Reproduction folder (the shards' common --out).
        #[arg(default_value = "runs/reproduce")]
        dir: PathBuf,
    },
    /// Every saved policy, fuzzy and the sweep's best constant under shifted starts and
    /// physics, one factor at a time: the robustness table, the paper's claims, a figure.
    Robustness(RobustnessArgs),
    /// Table 3 from a reproduction folder, beside the paper's rows: printed (compact on a
    /// terminal, else Markdown), then written to table3.md (with all its notes) and
    /// table3.csv in the folder.
    Compare {
        /// Reproduction folder.
        #[arg(default_value = "runs/reproduce")]
        dir: PathBuf,
    },
    /// Regression guard: reproduce with fixed seeds and check every metric's bounds.
    Check(CheckArgs),
    /// Print the resolved configuration of an experiment: the built-in defaults, or
    /// `--config` laid over them (`experiments/defaults.toml` is this output for constant).
    Config(ConfigArgs),
}

#[derive(Args)]
struct RunArgs {
    /// The experiment.
    #[arg(value_enum)]
    experiment: ExperimentKind,
    /// Number of episodes (default: the paper's figure, 30; ddpg 50).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    episodes: Option<u64>,
    /// Seed of every random stream.
    #[arg(long, value_parser = clap::value_parser!(u64).range(..=experiment::MAX_SEED))]
    seed: Option<u64>,
    /// Experiment file laid over the built-in defaults.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Run folder (default runs/<experiment>/seed-<seed>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace the run already in the folder: the files pegrl wrote there (its eval/
    /// included) are removed first; any other file is refused, never removed.
    #[arg(long)]
    force: bool,
    /// (constant only) The constant stiffness K1 (x, y), K2 (z), K3 (rotation), as DDPG's
    /// action, e.g. 4,1,0.1; each within continuous.stiffness_range.
    #[arg(long, value_name = "K1,K2,K3")]
    stiffness: Option<StiffnessList>,
}

#[derive(Args)]
struct SweepArgs {
    /// The stiffness grid A, increasing; every (K1, K2, K3) in A³ is run (default: the
    /// configuration's discrete.stiffness_actions, the paper's {0.1, 1, 1.5, 2, 4}).
    #[arg(long, value_name = "K,K,…")]
    grid: Option<StiffnessList>,
    /// Episodes per constant.
    #[arg(long, default_value_t = experiment::EVAL_EPISODES as u64, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    episodes: u64,
    /// Seed of the start poses and the sensor: that of `pegrl eval`'s default evaluation,
    /// so the sweep and every saved policy's evaluation see the same starts.
    #[arg(long, value_parser = clap::value_parser!(u64).range(..=experiment::MAX_SEED), default_value_t = experiment::EVAL_SEED)]
    seed: u64,
    /// Experiment file laid over the built-in defaults (its physics and task are used).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "runs/sweep")]
    out: PathBuf,
    /// Replace the sweep already in the folder (only the files pegrl wrote there).
    #[arg(long)]
    force: bool,
}

#[derive(Args)]
struct EvalArgs {
    /// policy.qtable (position, SARSA), actor.txt (DDPG), or a run folder holding one.
    #[arg(long)]
    policy: PathBuf,
    /// Number of episodes.
    #[arg(long, default_value_t = experiment::EVAL_EPISODES as u64, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    episodes: u64,
    /// Seed of the evaluation's random streams (default: 1 000 000, the held-out start set
    /// that every default evaluation and `pegrl sweep` share; no training seed reaches it).
    #[arg(long, value_parser = clap::value_parser!(u64).range(..=experiment::MAX_SEED))]
    seed: Option<u64>,
    /// Experiment file (default: config.toml beside the policy, else built-in defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Initial tilt range, degrees.
    #[arg(long, value_name = "A..B")]
    tilt_deg: Option<Range>,
    /// Initial lateral offset range, mm.
    #[arg(long, value_name = "A..B")]
    offset_mm: Option<Range>,
    /// Output folder (default: eval/ beside the policy).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace the evaluation already in the folder (only the files pegrl wrote there);
    /// without it only an evaluation of the same policy and configuration is replaced.
    #[arg(long)]
    force: bool,
}

#[derive(Args)]
struct CalibrateArgs {
    /// Seed of the calibration poses and the sensor noise.
    #[arg(long, value_parser = clap::value_parser!(u64).range(..=experiment::MAX_SEED), default_value_t = 1)]
    seed: u64,
    /// Experiment file whose [sensor] and [calibration] sections are used.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output folder for calibration.csv and the figure.
    #[arg(long, default_value = "runs/calibration")]
    out: PathBuf,
    /// Replace the calibration already in the folder (only the files pegrl wrote there).
    #[arg(long)]
    force: bool,
}

#[derive(Args)]
struct ReproduceArgs {
    /// Number of seeds (1..=N).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    seeds: u64,
    /// Output folder.
    #[arg(long, default_value = "runs/reproduce")]
    out: PathBuf,
    /// Run only shard I of N (1-based), e.g. 2/8, or `slurm` for the array task's
    /// (SLURM_ARRAY_TASK_ID of SLURM_ARRAY_TASK_COUNT); each shard runs 1/N of the sweep too.
    #[arg(long, value_name = "I/N|slurm")]
    shard: Option<Shard>,
    /// Episodes of every training run (default: each experiment's own); the evaluations and
    /// the sweep keep their 100 (for a quick run, add --no-sweep or --sweep-grid 1, and
    /// --no-robustness).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    episodes: Option<u64>,
    /// Experiment file laid over every experiment's defaults (it must not set
    /// run.experiment).
    #[arg(long)]
    config: Option<PathBuf>,
    /// The constant-stiffness sweep's grid (default: discrete.stiffness_actions).
    #[arg(long, value_name = "K,K,…", conflicts_with = "no_sweep")]
    sweep_grid: Option<StiffnessList>,
    /// Run no constant-stiffness sweep (a finished sweep already in the folder still gives
    /// Table 3 its baseline rows).
    #[arg(long)]
    no_sweep: bool,
    /// Run no robustness table after the sweep (`pegrl robustness DIR` makes it later).
    #[arg(long)]
    no_robustness: bool,
}

#[derive(Args)]
struct RobustnessArgs {
    /// Reproduction folder (its saved policies, fuzzy run and sweep).
    #[arg(default_value = "runs/reproduce")]
    dir: PathBuf,
    /// Episodes per evaluation (every method, every level), from the evaluation seed.
    #[arg(long, default_value_t = experiment::EVAL_EPISODES as u64, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    episodes: u64,
}

#[derive(Args)]
struct CheckArgs {
    /// Expectations file.
    #[arg(long, default_value = "experiments/expectations.toml")]
    expect: PathBuf,
    /// Reproduction folder, filled with what is missing, then checked (default: a finished
    /// runs/reproduce of the same configuration and seeds, reused as it is, else runs/check).
    #[arg(long)]
    dir: Option<PathBuf>,
    /// Seeds (default: the expectations file's).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    seeds: Option<u64>,
    /// Check the folder as it is, without running what is missing or stale.
    #[arg(long)]
    reuse: bool,
    /// Experiment file laid over every experiment's defaults (e.g. a broken `[sarsa]
    /// epsilon = 1.0` to see the guard fail); use its own --dir.
    #[arg(long)]
    config: Option<PathBuf>,
}

#[derive(Args)]
struct ConfigArgs {
    /// The experiment (default: the file's run.experiment, else constant).
    #[arg(value_enum)]
    experiment: Option<ExperimentKind>,
    /// Experiment file laid over the built-in defaults.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Write `experiments/defaults.toml`'s text (units header and all) instead of the bare
    /// configuration.
    #[arg(long)]
    reference: bool,
}

/// A closed interval `A..B` of finite numbers with A ≤ B, as the range flags take it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Range {
    lo: f64,
    hi: f64,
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

/// A comma-separated list of stiffnesses, each a finite number > 0 (N/mm or N·m/rad).
#[derive(Debug, Clone, PartialEq)]
struct StiffnessList(Vec<f64>);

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

impl From<Range> for [f64; 2] {
    fn from(r: Range) -> Self {
        [r.lo, r.hi]
    }
}

fn run_experiment(args: RunArgs) -> Result<()> {
    let kind = args.experiment;
    let mut cfg = config_file::resolve(Some(kind), args.config.as_deref())?;
    if let Some(e) = args.episodes {
        cfg.run.episodes = e as usize;
    }
    if let Some(s) = args.seed {
        cfg.run.seed = s;
    }
    if let Some(StiffnessList(k)) = args.stiffness {
        if kind != ExperimentKind::Constant {
            return Err(Error::Usage(format!(
                "--stiffness sets the constant baseline's stiffness; the {kind} experiment \
                 chooses its own"
            )));
        }
        let [lo, hi] = cfg.continuous.stiffness_range;
        match k.as_slice() {
            &[k1, k2, k3] if k.iter().all(|v| lo <= *v && *v <= hi) => {
                cfg.constant.stiffness = [k1, k2, k3];
            }
            [_, _, _] => {
                return Err(Error::Usage(format!(
                    "--stiffness: every value must be in continuous.stiffness_range [{lo}, {hi}], \
                     got {k:?}"
                )));
            }
            _ => {
                return Err(Error::Usage(format!(
                    "--stiffness takes three values K1,K2,K3 (x and y, z, rotation), got {}",
                    k.len()
                )));
            }
        }
    }
    cfg.validate("<command line>")?;
    let out = args.out.unwrap_or_else(|| experiment::default_out_dir(kind, cfg.run.seed));
    manifest::claim(&out, FolderKind::Run, args.force, None)?;
    experiment::prepare_out_dir(&out)?;
    let bar = Progress::new(cfg.run.episodes as u64, kind.name());
    let result = experiment::run(&cfg, &mut |done, ok| {
        bar.set_with(done as u64, format!("success {ok}/{done}"));
    })?;
    bar.finish();
    experiment::write_run(&out, &cfg, &result)?;
    let n = result.episodes.len();
    let ok = result.episodes.iter().filter(|e| e.success).count();
    let mut steps: Vec<usize> = result.episodes.iter().map(|e| e.steps).collect();
    steps.sort_unstable();
    say!(
        "{kind}: {n} episodes, success {ok}/{n} ({:.0} %), median adjustment steps {}, results in {}",
        100.0 * ok as f64 / n as f64,
        steps[n / 2],
        out.display()
    )?;
    Ok(())
}

fn eval(args: EvalArgs) -> Result<()> {
    let policy = args.policy;
    let loaded = experiment::load_policy(&policy)?;
    let policy_dir = if policy.is_dir() {
        policy.clone()
    } else {
        policy.parent().map(PathBuf::from).unwrap_or_default()
    };
    let beside = policy_dir.join(experiment::files::CONFIG);
    let config_path = args.config.or_else(|| beside.exists().then_some(beside));
    let kind = match &loaded {
        experiment::Policy::QTable(t) => t
            .meta_value("experiment")
            .unwrap_or("sarsa")
            .parse()
            .map_err(|e| Error::format(&policy, format!("meta experiment: {e}")))?,
        experiment::Policy::Actor(_) => ExperimentKind::Ddpg,
    };
    let mut cfg = config_file::resolve(Some(kind), config_path.as_deref())?;
    cfg.run.episodes = args.episodes as usize;
    cfg.run.seed = args.seed.unwrap_or_else(|| experiment::eval_seed(cfg.run.seed));
    if let Some(t) = args.tilt_deg {
        cfg.task.tilt_deg = t.into();
    }
    if let Some(o) = args.offset_mm {
        cfg.task.offset_mm = o.into();
    }
    cfg.validate("<command line>")?;
    let out = args.out.unwrap_or_else(|| policy_dir.join(experiment::files::EVAL_DIR));
    let bar = Progress::new(cfg.run.episodes as u64, "eval");
    let result = experiment::write_evaluation_into(
        &out,
        &cfg,
        &loaded,
        &mut |done, ok| {
            bar.set_with(done as u64, format!("success {ok}/{done}"));
        },
        args.force,
    )?;
    bar.finish();
    let n = result.episodes.len();
    let ok = result.episodes.iter().filter(|e| e.success).count();
    say!(
        "eval: success {ok}/{n} ({:.1} %), results in {}",
        100.0 * ok as f64 / n as f64,
        out.display()
    )?;
    Ok(())
}

fn calibrate(args: CalibrateArgs) -> Result<()> {
    let cfg = config_file::resolve(None, args.config.as_deref())?;
    let out = args.out;
    manifest::claim(&out, FolderKind::Calibration, args.force, None)?;
    experiment::prepare_out_dir(&out)?;
    let report = pegrl::sim::calibrate::run_calibration(&cfg.sensor, &cfg.calibration, args.seed)?;
    report.write_csv(&out.join("calibration.csv"))?;
    let force = |rows: &[[f64; 6]]| rows.iter().map(|r| [r[0], r[1], r[2]]).collect::<Vec<_>>();
    pegrl::report::plot::calibration_figure(
        &force(&report.raw),
        &force(&report.compensated),
        "Fig. 11: gravity compensation",
        &out.join("fig11-gravity-compensation"),
    )?;
    manifest::write(&out, FolderKind::Calibration, None)?;
    say!("{}", report.summary())?;
    say!("results in {}", out.display())?;
    Ok(())
}

/// Refuse an overlay that names `run.experiment` for a command that chooses the
/// experiments itself, saying why, before the configuration's own check would blame an
/// experiment the user never asked for ("the command asks for `constant`"). A file that
/// cannot be read or parsed is left to that check, which names the problem.
fn refuse_named_experiment(overlay: Option<&Path>, command: &str, why: &str) -> Result<()> {
    let Some(path) = overlay else { return Ok(()) };
    let Ok(text) = std::fs::read_to_string(path) else { return Ok(()) };
    let Ok(value) = text.parse::<toml::Table>() else { return Ok(()) };
    if let Some(named) = value.get("run").and_then(|r| r.get("experiment")) {
        return Err(Error::config(
            path.display().to_string(),
            "run.experiment",
            format!("is {named}, but `pegrl {command}` {why}: remove the field from the file"),
        ));
    }
    Ok(())
}

fn sweep(args: SweepArgs) -> Result<()> {
    use pegrl::experiment::{reproduce, sweep};
    refuse_named_experiment(
        args.config.as_deref(),
        "sweep",
        "runs the constant experiment (its physics and task are taken from the file)",
    )?;
    let cfg = sweep::base_config(args.config.as_deref(), args.episodes as usize, args.seed)?;
    let grid = match args.grid {
        Some(StiffnessList(g)) => g,
        None => cfg.discrete.stiffness_actions.clone(),
    };
    // Every input is checked before the output folder is touched.
    sweep::validate_grid(&grid, &cfg, "--grid")?;
    experiment::prepare_out_dir(&args.out)?;
    let cells = grid.len().pow(3) as u64;
    let bar = Progress::new(cells, "sweep");
    let started = std::time::Instant::now();
    let rows = reproduce::run_sweep(&args.out, &cfg, &grid, args.force, &|| bar.inc())?;
    bar.finish();
    let baseline =
        pegrl::report::Baseline::of(&rows).ok_or_else(|| Error::Other("empty sweep".into()))?;
    let line = |what: &str, r: &sweep::SweepRow| {
        format!(
            "{what}: K1 = {}, K2 = {}, K3 = {}: success {:.0} %, {:.1} steps, mean reward {:.3}",
            r.k1,
            r.k2,
            r.k3,
            100.0 * r.success_rate,
            r.mean_steps,
            r.mean_reward
        )
    };
    say!(
        "sweep: {} constants × {} episodes (seed {}) in {:.1} s, results in {}",
        rows.len(),
        args.episodes,
        args.seed,
        started.elapsed().as_secs_f64(),
        args.out.display()
    )?;
    say!("{}", line("best constant", &baseline.best))?;
    say!("{}", line("best single stiffness", &baseline.best_uniform))?;
    Ok(())
}

fn reproduce(args: ReproduceArgs) -> Result<()> {
    refuse_named_experiment(
        args.config.as_deref(),
        "reproduce",
        "lays the file over every experiment",
    )?;
    let mut opts = ReproduceOptions::new(args.out);
    opts.overlay = args.config;
    opts.seeds = args.seeds as usize;
    opts.episodes = args.episodes.map(|e| e as usize);
    opts.shard = args.shard;
    opts.sweep_grid = match (args.no_sweep, args.sweep_grid) {
        (true, _) => Some(Vec::new()),
        (false, Some(StiffnessList(g))) => Some(g),
        (false, None) => None,
    };
    let started = std::time::Instant::now();
    let total = pegrl::experiment::reproduce::jobs(&opts).len() as u64;
    let bar = Progress::new(total, "reproduce");
    let summary = pegrl::experiment::reproduce::reproduce(&opts, &|done, total| {
        bar.set(done as u64, total as u64);
    })?;
    bar.finish();
    for (dir, why) in &summary.damaged {
        tell!("warning: {} failed its manifest and was run again: {why}", dir.display());
    }
    let robustness = if summary.aggregate.is_some() && !args.no_robustness {
        Some(robustness_table(&opts.out, experiment::EVAL_EPISODES)?)
    } else {
        None
    };
    let evaluated = match summary.evaluated {
        0 => String::new(),
        n => format!(", {n} of them with their saved policy evaluated again"),
    };
    let swept = match (summary.swept, opts.shard) {
        (false, _) => "",
        (true, None) => ", and the constant-stiffness sweep",
        (true, Some(_)) => ", and its part of the constant-stiffness sweep",
    };
    say!(
        "reproduce: {} runs ({} run now, {} already finished{evaluated}){swept} in {:.1} s, results in {}",
        summary.jobs,
        summary.ran,
        summary.skipped,
        started.elapsed().as_secs_f64(),
        opts.out.display()
    )?;
    if let Some(line) = robustness {
        say!("{line}")?;
    }
    if summary.aggregate.is_some() {
        say!("")?;
        show_table(&pegrl::report::table3(&opts.out)?, &opts.out)?;
    } else {
        say!("shard done: run `pegrl merge {}` once every shard has finished", opts.out.display())?;
    }
    Ok(())
}

fn merge(dir: PathBuf) -> Result<()> {
    let aggregate = pegrl::experiment::reproduce::merge(&dir)?;
    show_table(&aggregate.table, &dir)?;
    say!("merge: {} figures and Table 3 in {}", aggregate.figures.len(), dir.display())?;
    say!(
        "the robustness table is evaluation work merge does not run: `pegrl robustness {}` makes it",
        dir.display()
    )?;
    Ok(())
}

/// Evaluate the reproduction in `dir` under every robustness condition and write the
/// table; the summary line to print.
fn robustness_table(dir: &std::path::Path, episodes: usize) -> Result<String> {
    use pegrl::experiment::robustness::{RobustnessOptions, count, robustness};
    let opts = RobustnessOptions { dir: dir.to_path_buf(), episodes };
    let started = std::time::Instant::now();
    let bar = Progress::new(count(&opts)? as u64, "robustness");
    let run = robustness(&opts, &|| bar.inc())?;
    bar.finish();
    let files = pegrl::report::robustness::write(dir, &run)?;
    let mut text = format!(
        "robustness: {} evaluations ({} run now) × {episodes} episodes in {:.1} s, table in {}",
        run.evaluations.len(),
        run.ran,
        started.elapsed().as_secs_f64(),
        files.md.display()
    );
    for claim in pegrl::report::robustness::claims(&files.rows) {
        text.push_str(&format!("\n  {} claim: {}", claim.method.name(), claim.verdict));
    }
    for m in &run.missing {
        text.push_str(&format!("\n  left out: {m}"));
    }
    Ok(text)
}

fn robustness(args: RobustnessArgs) -> Result<()> {
    let line = robustness_table(&args.dir, args.episodes as usize)?;
    say!("{line}")?;
    Ok(())
}

/// Table 3 on stdout: on a terminal the compact table, elsewhere (a file, a pipe) the
/// Markdown that `table3.md` holds.
fn show_table(table: &pegrl::report::Table3, dir: &Path) -> Result<()> {
    if std::io::stdout().is_terminal() {
        let width = console::Term::stdout().size_checked().map_or(120, |(_, w)| w);
        say_raw!("{}", table.compact(width))?;
        say!("The full table with its notes: {}", dir.join(pegrl::report::TABLE3_MD).display())
    } else {
        say_raw!("{}", table.markdown())
    }
}

fn compare(dir: PathBuf) -> Result<()> {
    manifest::verify_reproduction(&dir)?;
    let table = pegrl::report::table3(&dir)?;
    // The table is shown before the files are written, so that a folder that cannot be
    // written (read-only, full) still shows it; the files are written even when stdout
    // fails, and the first error is the one reported.
    let shown =
        show_table(&table, &dir).and_then(|()| match pegrl::report::robustness_pointer(&dir) {
            Some(pointer) => say!("\n{pointer}"),
            None => Ok(()),
        });
    let written = table.write(&dir).map_err(|e| {
        Error::Other(format!(
            "cannot write Table 3 into {} ({e}); the table was printed before the attempt",
            dir.display()
        ))
    });
    if let Ok((md, csv)) = &written {
        // On stderr too, so that the table is found when stdout went nowhere (`>&-`, which
        // the Rust runtime turns into /dev/null before main, so it cannot be detected).
        tell!("compare: Table 3 written to {} and {}", md.display(), csv.display());
    }
    shown.and(written).map(|_| ())
}

fn check(args: CheckArgs) -> Result<ExitCode> {
    refuse_named_experiment(
        args.config.as_deref(),
        "check",
        "lays the file over every experiment",
    )?;
    let expectations = pegrl::report::Expectations::load(&args.expect)?;
    let seeds = args.seeds.unwrap_or(expectations.seeds as u64);
    let mut opts = ReproduceOptions::new(args.dir.clone().unwrap_or_else(|| "runs/check".into()));
    opts.seeds = seeds as usize;
    opts.overlay = args.config.clone();
    let dir = if args.reuse {
        opts.out.clone()
    } else if args.dir.is_none() && reusable(&opts, expectations.needs_robustness())? {
        PathBuf::from(REPRODUCE_DIR)
    } else {
        reproduce(ReproduceArgs {
            seeds,
            out: opts.out.clone(),
            shard: None,
            episodes: None,
            config: args.config,
            sweep_grid: None,
            no_sweep: false,
            no_robustness: !expectations.needs_robustness(),
        })?;
        opts.out.clone()
    };
    manifest::verify_reproduction(&dir)?;
    let lines = pegrl::report::check(&dir, &expectations)?;
    let runs = pegrl::report::read_runs(&dir)?;
    let found = |k: &ExperimentKind| runs.get(k).map_or(0, Vec::len);
    let counts: Vec<String> =
        ExperimentKind::ALL.iter().map(|k| format!("{k} {}", found(k))).collect();
    let short = ExperimentKind::ALL.iter().any(|k| found(k) as u64 != seeds);
    say!(
        "check: {}: finished runs per method: {}{}",
        dir.display(),
        counts.join(", "),
        if short { format!(" (the check asks for {seeds} each)") } else { String::new() }
    )?;
    let mut failed = 0;
    for line in &lines {
        if !line.pass {
            failed += 1;
        }
        say!("{line}")?;
    }
    say!("check: {} of {} bounds hold", lines.len() - failed, lines.len())?;
    Ok(if failed == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// `pegrl reproduce`'s default folder, which `check` reuses when it holds what check
/// would run.
const REPRODUCE_DIR: &str = "runs/reproduce";

/// Whether [`REPRODUCE_DIR`] is a finished reproduction of `opts` (its folder aside), said
/// on stdout either way, so the log shows which folder the check read.
fn reusable(opts: &ReproduceOptions, needs_robustness: bool) -> Result<bool> {
    let candidate = ReproduceOptions { out: REPRODUCE_DIR.into(), ..opts.clone() };
    if !candidate.out.is_dir() {
        return Ok(false);
    }
    match pegrl::report::unfinished_reproduction(&candidate, needs_robustness)? {
        None => {
            say!(
                "check: reusing {REPRODUCE_DIR}, a finished reproduction of the same \
                 configuration and seeds 1 to {} (nothing is run)",
                opts.seeds
            )?;
            Ok(true)
        }
        Some(why) => {
            say!(
                "check: not reusing {REPRODUCE_DIR} ({why}); reproducing into {}",
                opts.out.display()
            )?;
            Ok(false)
        }
    }
}

fn show_config(args: ConfigArgs) -> Result<()> {
    let cfg = config_file::resolve(args.experiment, args.config.as_deref())?;
    if args.reference {
        say_raw!("{}", config_file::reference_text(&cfg))?;
    } else {
        say_raw!("{}", cfg.to_toml())?;
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Only the commands that run work in parallel read the thread count (and
    // SLURM_CPUS_PER_TASK), so that a bad value never stops `config`, `compare` and the
    // other commands, which run on the main thread.
    let parallel = matches!(
        cli.command,
        Command::Sweep(_) | Command::Reproduce(_) | Command::Robustness(_) | Command::Check(_)
    );
    let threads = if parallel {
        cli::threads::configure(cli.threads.map(|n| n as usize)).map(Some)
    } else {
        Ok(None)
    };
    let outcome = threads.and_then(|threads| {
        // A log (stderr not a terminal) says what the allocation gave, as --verbose does.
        if let Some(threads) = threads
            && (cli.verbose || !std::io::stderr().is_terminal())
        {
            tell!("pegrl: {threads}");
        }
        match cli.command {
            Command::Run(args) => run_experiment(args).map(|_| ExitCode::SUCCESS),
            Command::Eval(args) => eval(args).map(|_| ExitCode::SUCCESS),
            Command::Calibrate(args) => calibrate(args).map(|_| ExitCode::SUCCESS),
            Command::Sweep(args) => sweep(args).map(|_| ExitCode::SUCCESS),
            Command::Reproduce(args) => reproduce(args).map(|_| ExitCode::SUCCESS),
            Command::Robustness(args) => robustness(args).map(|_| ExitCode::SUCCESS),
            Command::Merge { dir } => merge(dir).map(|_| ExitCode::SUCCESS),
            Command::Compare { dir } => compare(dir).map(|_| ExitCode::SUCCESS),
            Command::Check(args) => check(args),
            Command::Config(args) => show_config(args).map(|_| ExitCode::SUCCESS),
        }
    });
    match outcome {
        Ok(code) => code,
        // The reader of stdout stopped reading: nothing to tell it (see cli::output).
        Err(e) if cli::output::is_closed_pipe(&e) => ExitCode::from(1),
        // Command-line mistakes exit 2, as clap's own; every other failure 1.
        Err(e @ Error::Usage(_)) => {
            tell!("error: {e}");
            ExitCode::from(2)
        }
        Err(e) => {
            tell!("error: {e}");
            ExitCode::from(1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    }
}
