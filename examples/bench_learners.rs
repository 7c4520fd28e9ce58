//! pegrl's learners against reference implementations on standard tasks (issue 15).
//!
//! ```text
//! # DDPG on Gymnasium's Pendulum-v1, rl-baselines3-zoo's hyperparameters, learning curves
//! cargo run --release --example bench_learners -- pendulum --seeds 0-9 \
//!     --out results/learners/pegrl_pendulum.csv
//! # the same with one of SB3's implementation choices (see docs/learners.md)
//! cargo run --release --example bench_learners -- pendulum --warmup random --init torch ...
//! # SARSA(λ = 0) on Sutton & Barto's windy gridworld
//! cargo run --release --example bench_learners -- windy --seeds 0-99
//! # figure and table from any number of curve CSVs (pegrl's and sb3_pendulum.py's)
//! cargo run --release --example bench_learners -- report results/learners/*.csv \
//!     --figure docs/figures/pendulum_ddpg.svg
//! ```
//!
//! Curve CSV: `algo,seed,step,eval_return,eval_std,train_wall_s,train_cpu_s`, the format of
//! `python/benchmarks/sb3_pendulum.py`. `eval_return` is the mean return of 10 deterministic
//! episodes (the current actor, no noise) from the starts drawn with reset seeds
//! 1 000 000 + 1000·seed + k, the same at every evaluation point; the times are training
//! only (evaluations excluded), wall and CPU (user + system of the process).

#[path = "../tests/support/pendulum.rs"]
mod pendulum;
#[path = "../tests/support/windy.rs"]
mod windy;

use clap::{Parser, Subcommand, ValueEnum};
use pegrl::agents::ddpg::{Ddpg, DdpgConfig};
use pegrl::agents::nn::{Activation, Mlp};
use pegrl::agents::sarsa::{Sarsa, SarsaConfig};
use pegrl::env::{Agent, Environment};
use pegrl::seeding::{self, Stream};
use pendulum::Pendulum;
use rand::RngExt;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;
use windy::WindyGridworld;

#[derive(Parser)]
#[command(about = "pegrl's learners on reference tasks")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// DDPG on Pendulum-v1, learning curves as CSV.
    Pendulum(PendulumArgs),
    /// SARSA on the windy gridworld: episodes completed in 8000 steps per seed.
    Windy {
        /// Seeds, `a-b` or a comma list.
        #[arg(long, default_value = "0-99")]
        seeds: String,
        /// Step budget.
        #[arg(long, default_value_t = 8000)]
        steps: usize,
        /// CSV of the mean cumulative episode count every 100 steps (Figure 6.3's curve).
        #[arg(long)]
        curve: Option<PathBuf>,
        /// SVG of that curve.
        #[arg(long)]
        figure: Option<PathBuf>,
    },
    /// Table (and figure) from curve CSVs.
    Report {
        /// Curve CSVs.
        inputs: Vec<PathBuf>,
        /// SVG figure of the curves with 95 % bootstrap bands of the mean.
        #[arg(long)]
        figure: Option<PathBuf>,
        /// Only these algo labels in the figure (comma list; all by default).
        #[arg(long)]
        plot: Option<String>,
    },
}

#[derive(Clone, Copy, PartialEq, ValueEnum)]
enum Warmup {
    /// pegrl's `Agent`: the actor with exploration noise acts from the first step; updates
    /// start once the memory holds `learning_starts` transitions.
    Policy,
    /// SB3's off-policy loop: uniformly random actions for the first `learning_starts`
    /// steps, then the actor with noise, updates from step `learning_starts + 1`.
    Random,
}

#[derive(Clone, Copy, PartialEq, ValueEnum)]
enum Init {
    /// pegrl's: He-uniform before ReLU, biases 0, last layer U(±3·10⁻³).
    Pegrl,
    /// PyTorch's `nn.Linear` default (SB3's): weights and biases U(±1/√fan_in).
    Torch,
}

#[derive(clap::Args)]
struct PendulumArgs {
    /// Seeds, `a-b` or a comma list.
    #[arg(long, default_value = "0-9")]
    seeds: String,
    /// Environment steps (zoo: 20000).
    #[arg(long, default_value_t = 20_000)]
    steps: usize,
    /// Evaluate every this many steps (and at step 0).
    #[arg(long, default_value_t = 1000)]
    eval_every: usize,
    /// Episodes per evaluation.
    #[arg(long, default_value_t = 10)]
    eval_episodes: usize,
    #[arg(long, value_enum, default_value_t = Warmup::Policy)]
    warmup: Warmup,
    #[arg(long, value_enum, default_value_t = Init::Pegrl)]
    init: Init,
    /// Minibatch size (SB3 DDPG default 256).
    #[arg(long, default_value_t = 256)]
    batch: usize,
    /// τ (SB3 DDPG default 0.005).
    #[arg(long, default_value_t = 0.005)]
    tau: f64,
    /// Evaluation starts (θ, θ̇) per seed and episode, `seed,episode,theta,theta_dot`
    /// (`python/benchmarks/eval_starts.py`: Gymnasium's, the same as SB3's evaluation);
    /// without it, pegrl's own draws from reset seeds 1 000 000 + 1000·seed + k.
    #[arg(long)]
    eval_starts: Option<PathBuf>,
    /// Label in the CSV's `algo` column (default: from the options).
    #[arg(long)]
    label: Option<String>,
    /// Output CSV (appended to; the header is written if it is new).
    #[arg(long, default_value = "results/learners/pegrl_pendulum.csv")]
    out: PathBuf,
}

fn parse_seeds(spec: &str) -> Vec<u64> {
    if let Some((a, b)) = spec.split_once('-') {
        (a.parse().expect("seed")..=b.parse().expect("seed")).collect()
    } else {
        spec.split(',').map(|s| s.parse().expect("seed")).collect()
    }
}

/// rl-baselines3-zoo `hyperparams/ddpg.yml`, `Pendulum-v1`: gamma 0.98, buffer_size 200000,
/// learning_starts 10000, normal noise std 0.1 (on the action scaled to [−1, 1]: σ = 0.05 of
/// the range 4), learning_rate 1e-3 (both networks), net_arch [400, 300], train_freq 1,
/// gradient_steps 1; SB3's DDPG defaults batch 256, τ 0.005.
fn zoo_config(args: &PendulumArgs) -> DdpgConfig {
    DdpgConfig {
        actor_lr: 1e-3,
        critic_lr: 1e-3,
        target_update_rate: args.tau,
        batch_size: args.batch,
        memory_size: 200_000,
        gamma: 0.98,
        actor_hidden: vec![400, 300],
        critic_hidden: vec![400, 300],
        noise_sigma0: 0.05,
        noise_decay: 1.0,
        noise_sigma_min: 0.05,
        learning_starts: 10_000,
        updates_per_step: 1,
        max_grad_norm: 0.0,
        ..DdpgConfig::default()
    }
}

/// A network of `layers` with PyTorch's default `nn.Linear` initialisation.
fn torch_init(input_dim: usize, layers: &[(usize, Activation)], rng: &mut seeding::Rng) -> Mlp {
    let mut net = Mlp::zeros(input_dim, layers);
    let params = net.params_mut();
    let (mut offset, mut fan_in) = (0, input_dim);
    for &(outputs, _) in layers {
        let bound = 1.0 / (fan_in as f64).sqrt();
        // Weights then biases, the layout of `Mlp::zeros`.
        for p in &mut params[offset..offset + fan_in * outputs + outputs] {
            *p = rng.random_range(-bound..bound) as f32;
        }
        offset += fan_in * outputs + outputs;
        fan_in = outputs;
    }
    assert_eq!(offset, params.len());
    net
}

/// A learner whose four networks start from PyTorch's initialisation, through
/// [`Ddpg::load`] (the public way to give a learner its weights).
fn torch_initialised(config: &DdpgConfig, seed: u64) -> Ddpg {
    let mut spec: Vec<_> = config.actor_hidden.iter().map(|&w| (w, Activation::Relu)).collect();
    spec.push((1, Activation::Tanh));
    let actor = torch_init(3, &spec, &mut seeding::rng(seed, Stream::NetworkInit, 0));
    let mut spec: Vec<_> = config.critic_hidden.iter().map(|&w| (w, Activation::Relu)).collect();
    spec.push((1, Activation::Identity));
    let critic = torch_init(4, &spec, &mut seeding::rng(seed, Stream::NetworkInit, 1));
    let dir = std::env::temp_dir().join(format!("bench_learners_{}_{seed}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let actor_text = format!(
        "pegrl-ddpg-actor 1\naction_low {:e}\naction_high {:e}\n{}",
        -pendulum::MAX_TORQUE,
        pendulum::MAX_TORQUE,
        actor.to_text().unwrap()
    );
    std::fs::write(dir.join("actor.txt"), actor_text).unwrap();
    std::fs::write(dir.join("critic.txt"), critic.to_text().unwrap()).unwrap();
    let agent = Ddpg::load(&dir, config, seed).unwrap_or_else(|e| panic!("{e}"));
    std::fs::remove_dir_all(&dir).ok();
    agent
}

/// CPU time (user + system) of this process, from `/proc/self/stat`; 0 elsewhere.
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return 0.0 };
    // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
    let rest = &stat[stat.rfind(')').map_or(0, |i| i + 2)..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f[11].parse::<f64>().unwrap_or(0.0) + f[12].parse::<f64>().unwrap_or(0.0);
    ticks / 100.0 // USER_HZ
}

/// Evaluation starts (θ, θ̇) by (seed, episode).
type Starts = BTreeMap<(u64, u64), (f64, f64)>;

/// The starts of `eval_starts.py`'s CSV.
fn read_starts(path: &Path) -> Starts {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    text.lines()
        .skip(1)
        .filter(|l| !l.is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let n = |i: usize| f[i].parse::<f64>().unwrap();
            ((f[0].parse().unwrap(), f[1].parse().unwrap()), (n(2), n(3)))
        })
        .collect()
}

/// Mean and standard deviation of the greedy return over `episodes` fixed starts: those of
/// `starts` if given, else drawn from reset seeds 1 000 000 + 1000·seed + k.
fn evaluate(agent: &mut Ddpg, seed: u64, episodes: usize, starts: Option<&Starts>) -> (f64, f64) {
    let mut env = Pendulum::default();
    let returns: Vec<f64> = (0..episodes as u64)
        .map(|k| {
            let mut obs = env.reset(1_000_000 + 1000 * seed + k);
            if let Some(starts) = starts {
                let &(theta, theta_dot) =
                    starts.get(&(seed, k)).unwrap_or_else(|| panic!("no start {seed},{k}"));
                env.set_state(theta, theta_dot);
                obs = env.observation();
            }
            let mut total = 0.0;
            loop {
                let step =
                    env.step(&agent.policy(&obs, false)).expect("an action inside the space");
                total += step.reward;
                let done = step.done();
                obs = step.observation;
                if done {
                    break total;
                }
            }
        })
        .collect();
    let mean = returns.iter().sum::<f64>() / returns.len() as f64;
    let var = returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / returns.len() as f64;
    (mean, var.sqrt())
}

fn run_pendulum(args: &PendulumArgs) {
    let config = zoo_config(args);
    let starts = args.eval_starts.as_deref().map(read_starts);
    let label = args.label.clone().unwrap_or_else(|| {
        let mut l = String::from("pegrl");
        if args.warmup == Warmup::Random {
            l.push_str("+random-warmup");
        }
        if args.init == Init::Torch {
            l.push_str("+torch-init");
        }
        l
    });
    if let Some(dir) = args.out.parent() {
        std::fs::create_dir_all(dir).unwrap();
    }
    let new = !args.out.exists();
    let mut out = std::fs::OpenOptions::new().create(true).append(true).open(&args.out).unwrap();
    if new {
        writeln!(out, "algo,seed,step,eval_return,eval_std,train_wall_s,train_cpu_s").unwrap();
    }
    for seed in parse_seeds(&args.seeds) {
        let mut agent = match args.init {
            Init::Pegrl => Ddpg::new(3, &[-2.0], &[2.0], &config, seed).unwrap(),
            Init::Torch => torch_initialised(&config, seed),
        };
        let mut env = Pendulum::default();
        let mut warm_rng = seeding::rng(seed, Stream::Exploration, u64::MAX);
        let (mut wall, mut cpu) = (0.0, 0.0);
        let mut record = |agent: &mut Ddpg, step: usize, wall: f64, cpu: f64| {
            let (mean, std) = evaluate(agent, seed, args.eval_episodes, starts.as_ref());
            writeln!(out, "{label},{seed},{step},{mean:?},{std:?},{wall:.3},{cpu:.3}").unwrap();
            out.flush().unwrap();
            eprintln!(
                "{label} seed {seed} step {step}: {mean:.1} (train {wall:.1} s, cpu {cpu:.1} s)"
            );
        };
        record(&mut agent, 0, 0.0, 0.0);
        let (mut episode, mut obs) = (0u64, Vec::new());
        let mut fresh = true;
        let (mut t0, mut c0) = (Instant::now(), cpu_seconds());
        for step in 0..args.steps {
            if fresh {
                obs = env.reset(100_000 * seed + episode);
                Agent::<Pendulum>::begin_episode(&mut agent);
                fresh = false;
            }
            let transition = if args.warmup == Warmup::Random && step < config.learning_starts {
                let action = vec![warm_rng.random_range(-2.0..2.0)];
                let s = env.step(&action).expect("an action inside the space");
                agent.remember(&obs, &action, s.reward, &s.observation, s.terminated);
                s
            } else {
                let action = Agent::<Pendulum>::act(&mut agent, &obs, true);
                let s = env.step(&action).expect("an action inside the space");
                Agent::<Pendulum>::learn(&mut agent, &obs, &action, &s);
                s
            };
            obs = transition.observation.clone();
            if transition.done() {
                Agent::<Pendulum>::end_episode(&mut agent);
                episode += 1;
                fresh = true;
            }
            if (step + 1) % args.eval_every == 0 {
                wall += t0.elapsed().as_secs_f64();
                cpu += cpu_seconds() - c0;
                record(&mut agent, step + 1, wall, cpu);
                (t0, c0) = (Instant::now(), cpu_seconds());
            }
        }
    }
}

/// Episodes SARSA (λ = 0, α = 0.5, ε = 0.1, γ = 1) completes within `budget` steps, and the
/// cumulative episode count after every step.
fn windy_run(seed: u64, budget: usize) -> Vec<usize> {
    let config =
        SarsaConfig { alpha: 0.5, gamma: 1.0, epsilon: 0.1, lambda: 0.0, trace_weight: 1.0 };
    let mut env = WindyGridworld::default();
    let mut agent = Sarsa::new(70, 4, config, seed).unwrap();
    let mut cumulative = Vec::with_capacity(budget);
    let mut episodes = 0;
    while cumulative.len() < budget {
        let mut obs = env.reset(0);
        Agent::<WindyGridworld>::begin_episode(&mut agent);
        while cumulative.len() < budget {
            let action = Agent::<WindyGridworld>::act(&mut agent, &obs, true);
            let step = env.step(&action).expect("an action inside the space");
            Agent::<WindyGridworld>::learn(&mut agent, &obs, &action, &step);
            obs = step.observation;
            if step.terminated {
                episodes += 1;
            }
            cumulative.push(episodes);
            if step.terminated {
                Agent::<WindyGridworld>::end_episode(&mut agent);
                break;
            }
        }
    }
    cumulative
}

fn run_windy(seeds: &str, steps: usize, curve: Option<&Path>, figure: Option<&Path>) {
    let runs: Vec<(u64, Vec<usize>)> =
        parse_seeds(seeds).into_iter().map(|s| (s, windy_run(s, steps))).collect();
    let counts: Vec<f64> = runs.iter().map(|(_, c)| *c.last().unwrap() as f64).collect();
    let (mean, sd) = mean_sd(&counts);
    let min = counts.iter().copied().fold(f64::INFINITY, f64::min);
    let max = counts.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    println!(
        "windy gridworld, {} seeds: episodes in {steps} steps mean {mean:.1}, sd {sd:.1}, \
         range {min}–{max}",
        counts.len()
    );
    if let Some(path) = curve {
        let mut f = std::fs::File::create(path).unwrap();
        writeln!(f, "step,mean_episodes").unwrap();
        for t in (0..steps).step_by(100).chain([steps - 1]) {
            let m = runs.iter().map(|(_, c)| c[t] as f64).sum::<f64>() / runs.len() as f64;
            writeln!(f, "{},{m:.2}", t + 1).unwrap();
        }
    }
    if let Some(path) = figure {
        draw_windy(&runs, steps, path);
        println!("figure: {}", path.display());
    }
}

/// Figure 6.3: episodes completed against time steps, the mean over seeds with the
/// range of the seeds, and S&B's ≈ 170 episodes at 8000 steps.
fn draw_windy(runs: &[(u64, Vec<usize>)], steps: usize, path: &Path) {
    use plotters::prelude::*;
    pegrl::draw::register_fonts().unwrap();
    let size = (800, 520);
    draw_windy_on(SVGBackend::new(path, size).into_drawing_area(), runs, steps);
    let png = path.with_extension("png");
    draw_windy_on(BitMapBackend::new(&png, size).into_drawing_area(), runs, steps);
}

fn draw_windy_on<DB: plotters::prelude::DrawingBackend>(
    root: plotters::drawing::DrawingArea<DB, plotters::coord::Shift>,
    runs: &[(u64, Vec<usize>)],
    steps: usize,
) {
    use plotters::prelude::*;
    let font = pegrl::draw::FONT_FAMILY;
    root.fill(&WHITE).unwrap();
    let max_ep = runs.iter().map(|(_, c)| c[steps - 1]).max().unwrap_or(1) as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption("SARSA (λ = 0, α = 0.5, ε = 0.1) on the windy gridworld", (font, 20))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d(0f64..steps as f64, 0f64..(max_ep * 1.05))
        .unwrap();
    chart
        .configure_mesh()
        .x_desc("time steps")
        .y_desc("episodes completed")
        .label_style((font, 14))
        .axis_desc_style((font, 15))
        .draw()
        .unwrap();
    let grid: Vec<usize> = (0..steps).step_by(50).chain([steps - 1]).collect();
    let at = |t: usize| runs.iter().map(move |(_, c)| c[t] as f64);
    let lo: Vec<(f64, f64)> =
        grid.iter().map(|&t| (t as f64 + 1.0, at(t).fold(f64::INFINITY, f64::min))).collect();
    let hi: Vec<(f64, f64)> =
        grid.iter().map(|&t| (t as f64 + 1.0, at(t).fold(f64::NEG_INFINITY, f64::max))).collect();
    let band: Vec<(f64, f64)> = hi.iter().copied().chain(lo.iter().rev().copied()).collect();
    let blue = RGBColor(31, 119, 180);
    chart.draw_series(std::iter::once(Polygon::new(band, blue.mix(0.2).filled()))).unwrap();
    chart
        .draw_series(LineSeries::new(
            grid.iter().map(|&t| (t as f64 + 1.0, at(t).sum::<f64>() / runs.len() as f64)),
            blue.stroke_width(2),
        ))
        .unwrap()
        .label(format!("pegrl SARSA, mean and range of {} seeds", runs.len()))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], blue.stroke_width(2)));
    let red = RGBColor(214, 39, 40);
    chart
        .draw_series(std::iter::once(Circle::new((8000.0, 170.0), 6, red.filled())))
        .unwrap()
        .label("Sutton & Barto, Figure 6.3: ≈ 170 episodes at 8000 steps")
        .legend(move |(x, y)| Circle::new((x + 10, y), 5, red.filled()));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font((font, 14))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .unwrap();
    root.present().unwrap();
}

fn mean_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (mean, var.sqrt())
}

/// Percentile bootstrap 95 % CI of the mean (10 000 resamples, fixed generator).
fn bootstrap_ci(x: &[f64], salt: u64) -> (f64, f64) {
    let mut rng = seeding::rng(salt, Stream::Replay, 7);
    let n = x.len();
    let mut means: Vec<f64> = (0..10_000)
        .map(|_| (0..n).map(|_| x[rng.random_range(0..n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    (means[249], means[9749])
}

/// One curve row.
struct Row {
    seed: u64,
    step: usize,
    ret: f64,
    wall: f64,
    cpu: f64,
}

/// The curves of every CSV by algo label. A run (algo, seed) counts only if it reached the
/// largest step of its algo (interrupted runs are left out), and once (the first file wins).
fn read_curves(inputs: &[PathBuf]) -> BTreeMap<String, Vec<Row>> {
    let mut runs: BTreeMap<(String, u64), Vec<Row>> = BTreeMap::new();
    for path in inputs {
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
        let mut here: BTreeMap<(String, u64), Vec<Row>> = BTreeMap::new();
        for line in text.lines().skip(1).filter(|l| !l.is_empty()) {
            let f: Vec<&str> = line.split(',').collect();
            let seed = f[1].parse().unwrap();
            here.entry((f[0].to_string(), seed)).or_default().push(Row {
                seed,
                step: f[2].parse().unwrap(),
                ret: f[3].parse().unwrap(),
                wall: f[5].parse().unwrap(),
                cpu: f.get(6).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN),
            });
        }
        for (key, rows) in here {
            runs.entry(key).or_insert(rows);
        }
    }
    let mut last: BTreeMap<String, usize> = BTreeMap::new();
    for ((algo, _), rows) in &runs {
        let m = rows.iter().map(|r| r.step).max().unwrap_or(0);
        let e = last.entry(algo.clone()).or_insert(0);
        *e = (*e).max(m);
    }
    let mut curves: BTreeMap<String, Vec<Row>> = BTreeMap::new();
    for ((algo, _), rows) in runs {
        if rows.iter().any(|r| r.step == last[&algo]) {
            curves.entry(algo).or_default().extend(rows);
        }
    }
    curves
}

fn report(inputs: &[PathBuf], figure: Option<&Path>, plot: Option<&str>) {
    let curves = read_curves(inputs);
    println!(
        "| algo | seeds | final return, mean | 95 % bootstrap CI | median | worst seed | \
         train wall s / seed | train CPU s / seed |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut finals_by_algo = BTreeMap::new();
    for (algo, rows) in &curves {
        let last = rows.iter().map(|r| r.step).max().unwrap();
        let finals: Vec<&Row> = rows.iter().filter(|r| r.step == last).collect();
        let rets: Vec<f64> = finals.iter().map(|r| r.ret).collect();
        let (mean, _) = mean_sd(&rets);
        let (lo, hi) = bootstrap_ci(&rets, 1);
        let mut sorted = rets.clone();
        sorted.sort_by(f64::total_cmp);
        let median = if sorted.len() % 2 == 1 {
            sorted[sorted.len() / 2]
        } else {
            0.5 * (sorted[sorted.len() / 2 - 1] + sorted[sorted.len() / 2])
        };
        let wall = mean_sd(&finals.iter().map(|r| r.wall).collect::<Vec<_>>()).0;
        let cpu = mean_sd(&finals.iter().map(|r| r.cpu).collect::<Vec<_>>()).0;
        println!(
            "| {algo} | {} | {mean:.1} | [{lo:.1}, {hi:.1}] | {median:.1} | {:.1} | {wall:.0} | \
             {cpu:.0} |",
            rets.len(),
            sorted[0]
        );
        let seeds: Vec<u64> = finals.iter().map(|r| r.seed).collect();
        finals_by_algo.insert(algo.clone(), (seeds, rets));
    }
    if let Some(path) = figure {
        let keep: Option<Vec<&str>> = plot.map(|p| p.split(',').collect());
        let selected: Vec<(&String, &Vec<Row>)> = curves
            .iter()
            .filter(|(a, _)| keep.as_ref().is_none_or(|k| k.contains(&a.as_str())))
            .collect();
        draw(&selected, path);
        println!("\nfigure: {}", path.display());
    }
}

fn draw(curves: &[(&String, &Vec<Row>)], path: &Path) {
    use plotters::prelude::*;
    pegrl::draw::register_fonts().unwrap();
    let size = (900, 560);
    draw_on(SVGBackend::new(path, size).into_drawing_area(), curves);
    let png = path.with_extension("png");
    draw_on(BitMapBackend::new(&png, size).into_drawing_area(), curves);
}

fn draw_on<DB: plotters::prelude::DrawingBackend>(
    root: plotters::drawing::DrawingArea<DB, plotters::coord::Shift>,
    curves: &[(&String, &Vec<Row>)],
) {
    use plotters::prelude::*;
    let font = pegrl::draw::FONT_FAMILY;
    root.fill(&WHITE).unwrap();
    let max_step = curves.iter().flat_map(|(_, r)| r.iter().map(|r| r.step)).max().unwrap_or(1);
    let mut chart = ChartBuilder::on(&root)
        .caption("DDPG on Pendulum-v1 (zoo hyperparameters)", (font, 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(0f64..max_step as f64, -1700f64..0f64)
        .unwrap();
    chart
        .configure_mesh()
        .x_desc("environment steps")
        .y_desc("greedy return (10 episodes), mean over seeds")
        .label_style((font, 14))
        .axis_desc_style((font, 15))
        .draw()
        .unwrap();
    let palette = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
        RGBColor(23, 190, 207),
    ];
    for (i, (algo, rows)) in curves.iter().enumerate() {
        let color = palette[i % palette.len()];
        let mut by_step: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
        for r in rows.iter() {
            by_step.entry(r.step).or_default().push(r.ret);
        }
        let stats: Vec<(f64, f64, f64, f64)> = by_step
            .iter()
            .map(|(&s, v)| {
                let (lo, hi) = bootstrap_ci(v, s as u64);
                (s as f64, mean_sd(v).0, lo, hi)
            })
            .collect();
        let band: Vec<(f64, f64)> = stats
            .iter()
            .map(|&(s, _, _, hi)| (s, hi))
            .chain(stats.iter().rev().map(|&(s, _, lo, _)| (s, lo)))
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(band, color.mix(0.2).filled()))).unwrap();
        let n = by_step.values().map(Vec::len).max().unwrap_or(0);
        chart
            .draw_series(LineSeries::new(
                stats.iter().map(|&(s, m, _, _)| (s, m)),
                color.stroke_width(2),
            ))
            .unwrap()
            .label(format!("{algo} ({n} seeds)"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::MiddleRight)
        .label_font((font, 14))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .unwrap();
    root.present().unwrap();
}

fn main() {
    match Cli::parse().command {
        Command::Pendulum(args) => run_pendulum(&args),
        Command::Windy { seeds, steps, curve, figure } => {
            run_windy(&seeds, steps, curve.as_deref(), figure.as_deref())
        }
        Command::Report { inputs, figure, plot } => {
            report(&inputs, figure.as_deref(), plot.as_deref())
        }
    }
}
