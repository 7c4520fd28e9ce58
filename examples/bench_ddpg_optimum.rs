//! pegrl's DDPG against the known optimum of two toy tasks, and against SB3 there
//! (issue 27; the measurements are in docs/learners.md and docs/measurements.md).
//!
//! ```text
//! # DdpgConfig::default() (Table 2 and our choices) on the point mass, 40 seeds
//! cargo run --release --example bench_ddpg_optimum -- run --task point-mass --seeds 0-39 \
//!     --label pegrl --out /tmp/gap.csv
//! # one choice changed: any DdpgConfig field as TOML, SB3's warm-up, SB3's initialisation
//! cargo run --release --example bench_ddpg_optimum -- run --task lqr --set 'init="he"' ...
//! cargo run --release --example bench_ddpg_optimum -- run --task lqr --random-steps 100 \
//!     --set learning_starts=100 ...
//! cargo run --release --example bench_ddpg_optimum -- run --task lqr --torch-init critic ...
//! # the table of gaps from any number of CSVs (this one's and sb3_ddpg_optimum.py's)
//! cargo run --release --example bench_ddpg_optimum -- report /tmp/gap*.csv
//! ```
//!
//! The tasks are those of `tests/support`: `point-mass` (x' = x + u, reward −|x'|: the
//! optimum pushes at the bound, u = clip(−x)) and `lqr` (`Regulator`, x' = x + u, reward
//! −(x² + 0.5u²): the optimum is the Riccati gain, inside the box). Each run trains one
//! learner per seed through the crate's episode loop and scores it after the episodes of
//! `--eval-at` by `tests/support/optimum.rs`.
//!
//! CSV: `label,task,seed,episode,policy,return,optimal,gap`, one row per evaluation;
//! `policy` is `saved` (the averaged actor `Ddpg::save` writes and `eval` runs) or `last`
//! (the current actor, what SB3 deploys); `gap` = (optimal − return)/|optimal|, the fraction
//! by which the policy falls short of the optimum.

#[path = "../tests/support/mod.rs"]
mod support;

use clap::{Parser, Subcommand, ValueEnum};
use pegrl::agents::ddpg::{Ddpg, DdpgConfig};
use pegrl::agents::nn::{Activation, Mlp};
use pegrl::env::runner::run_episode;
use pegrl::env::{Agent, Space};
use pegrl::seeding::{self, Stream};
use rand::RngExt;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use support::optimum::{KnownOptimum, evaluate, gap, reset_seed};
use support::{PointMass, Regulator};

#[derive(Parser)]
#[command(about = "pegrl's DDPG against the optimum of a task that has a known one")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train over seeds, score at set episodes, append rows to a CSV.
    Run(RunArgs),
    /// Median gap per task, label, episode and policy, from curve CSVs.
    Report {
        /// CSVs of `run` or of `sb3_ddpg_optimum.py`.
        inputs: Vec<PathBuf>,
    },
}

#[derive(Clone, Copy, PartialEq, ValueEnum)]
enum Task {
    PointMass,
    Lqr,
}

/// Which networks start from PyTorch's `nn.Linear` initialisation instead of `init`'s.
#[derive(Clone, Copy, PartialEq, ValueEnum)]
enum TorchInit {
    Actor,
    Critic,
    Both,
    /// Both, with every bias 0.
    BothZeroBias,
    /// Both, with the last layer's weights from U(±3·10⁻³).
    BothSmallLast,
}

#[derive(clap::Args)]
struct RunArgs {
    #[arg(long, value_enum)]
    task: Task,
    /// Seeds: numbers and ranges `a-b`, comma-separated.
    #[arg(long, default_value = "0-9")]
    seeds: String,
    /// Training episodes after which to score (as `--seeds`); the largest is the budget.
    #[arg(long, default_value = "25,50,100,200")]
    eval_at: String,
    /// `field=value` of `DdpgConfig` in TOML (repeatable), over `DdpgConfig::default()`.
    #[arg(long = "set")]
    set: Vec<String>,
    /// PyTorch's default initialisation (SB3's: weights and biases U(±1/√fan_in), every
    /// layer) for these networks, given to the learner through `Ddpg::load`.
    #[arg(long, value_enum)]
    torch_init: Option<TorchInit>,
    /// Steps at the start whose actions are drawn uniformly from the box and only stored
    /// (SB3's warm-up before `learning_starts`); 0: none.
    #[arg(long, default_value_t = 0)]
    random_steps: usize,
    /// The `label` column.
    #[arg(long, default_value = "pegrl")]
    label: String,
    /// Output CSV (appended to; the header is written if it is new).
    #[arg(long)]
    out: PathBuf,
}

/// A comma list of numbers and inclusive ranges `a-b`: `0-9`, `25,50,100`, `0-4,10`.
fn parse_list(spec: &str) -> Vec<u64> {
    let number = |s: &str| s.parse::<u64>().unwrap_or_else(|e| panic!("{spec:?}: {e}"));
    spec.split(',')
        .flat_map(|part| {
            let (first, last) = part.split_once('-').unwrap_or((part, part));
            number(first)..=number(last)
        })
        .collect()
}

/// `DdpgConfig::default()` with the `--set` fields.
fn config(set: &[String]) -> DdpgConfig {
    let config: DdpgConfig =
        toml::from_str(&set.join("\n")).unwrap_or_else(|e| panic!("--set: {e}"));
    config.validate("--set").unwrap_or_else(|e| panic!("{e}"));
    config
}

/// A network of `layers` with PyTorch's default `nn.Linear` initialisation, as
/// `TorchInit` varies it.
fn torch_network(
    input_dim: usize,
    layers: &[(usize, Activation)],
    variant: TorchInit,
    rng: &mut seeding::Rng,
) -> Mlp {
    let mut net = Mlp::zeros(input_dim, layers);
    let params = net.params_mut();
    let (mut offset, mut fan_in) = (0, input_dim);
    for (l, &(outputs, _)) in layers.iter().enumerate() {
        let bound = 1.0 / (fan_in as f64).sqrt();
        let last = l + 1 == layers.len();
        let weight_bound = if last && variant == TorchInit::BothSmallLast { 3e-3 } else { bound };
        // Weights then biases, the layout of `Mlp::zeros`.
        let weights = fan_in * outputs;
        for (k, p) in params[offset..offset + weights + outputs].iter_mut().enumerate() {
            let b = if k < weights { weight_bound } else { bound };
            let drawn = rng.random_range(-b..b) as f32;
            *p = if k >= weights && variant == TorchInit::BothZeroBias { 0.0 } else { drawn };
        }
        offset += weights + outputs;
        fan_in = outputs;
    }
    net
}

/// A learner whose networks start as `variant` says, given through [`Ddpg::load`] (the
/// public way to give a learner its weights); the others are `config`'s.
fn torch_initialised<E: KnownOptimum>(config: &DdpgConfig, seed: u64, variant: TorchInit) -> Ddpg {
    let fresh = Ddpg::for_env(&E::training(), config, seed).unwrap();
    let (obs_dim, action_dim) = (fresh.obs_dim(), fresh.action_dim());
    let spec = |hidden: &[usize], outputs, last| {
        let mut s: Vec<_> = hidden.iter().map(|&w| (w, Activation::Relu)).collect();
        s.push((outputs, last));
        s
    };
    let mut actor = fresh.actor_network().clone();
    let mut critic = fresh.critic_network().clone();
    if variant != TorchInit::Critic {
        let layers = spec(&config.actor_hidden, action_dim, Activation::Tanh);
        let mut rng = seeding::rng(seed, Stream::NetworkInit, 0);
        actor = torch_network(obs_dim, &layers, variant, &mut rng);
    }
    if variant != TorchInit::Actor {
        let layers = spec(&config.critic_hidden, 1, Activation::Identity);
        let mut rng = seeding::rng(seed, Stream::NetworkInit, 1);
        critic = torch_network(obs_dim + action_dim, &layers, variant, &mut rng);
    }
    let Space::Box { low, high } = E::training().action_space() else {
        unreachable!("a box of actions")
    };
    let dir = tempfile::tempdir().unwrap();
    let network: serde_json::Value = serde_json::from_str(&actor.to_text().unwrap()).unwrap();
    let actor_file = serde_json::json!({
        "format": "pegrl-ddpg-actor",
        "version": 2,
        "action_low": low,
        "action_high": high,
        "network": network["network"],
    });
    std::fs::write(dir.path().join("actor.txt"), actor_file.to_string()).unwrap();
    std::fs::write(dir.path().join("critic.txt"), critic.to_text().unwrap()).unwrap();
    Ddpg::load(dir.path(), config, seed).unwrap_or_else(|e| panic!("{e}"))
}

/// One training episode whose first actions, while fewer than `random_steps` steps were
/// taken in all, are drawn uniformly from the box and only stored (SB3's warm-up); returns
/// the steps it took.
fn warm_up_episode<E: KnownOptimum>(
    env: &mut E,
    agent: &mut Ddpg,
    reset_seed: u64,
    taken: usize,
    random_steps: usize,
    rng: &mut seeding::Rng,
) -> usize {
    let Space::Box { low, high } = env.action_space() else { unreachable!("a box of actions") };
    let mut obs = env.reset(reset_seed);
    Agent::<E>::begin_episode(agent);
    let mut steps = 0;
    loop {
        let random = taken + steps < random_steps;
        let action = if random {
            low.iter().zip(&high).map(|(&l, &h)| rng.random_range(l..h)).collect()
        } else {
            Agent::<E>::act(agent, &obs, true)
        };
        let step = env.step(&action).expect("an action in the box");
        if random {
            agent.remember(&obs, &action, step.reward, &step.observation, step.terminated);
        } else {
            Agent::<E>::learn(agent, &obs, &action, &step);
        }
        steps += 1;
        obs = step.observation.clone();
        if step.done() {
            break;
        }
    }
    Agent::<E>::end_episode(agent);
    steps
}

fn run<E: KnownOptimum>(args: &RunArgs) {
    let config = config(&args.set);
    let eval_at = parse_list(&args.eval_at);
    let budget = *eval_at.iter().max().expect("an evaluation point");
    let new = !args.out.exists();
    let mut out = std::fs::OpenOptions::new().create(true).append(true).open(&args.out).unwrap();
    if new {
        writeln!(out, "label,task,seed,episode,policy,return,optimal,gap").unwrap();
    }
    for seed in parse_list(&args.seeds) {
        let mut env = E::training();
        let mut agent = match args.torch_init {
            None => Ddpg::for_env(&env, &config, seed).unwrap(),
            Some(variant) => torch_initialised::<E>(&config, seed, variant),
        };
        let mut warm = seeding::rng(seed, Stream::Exploration, u64::MAX);
        let mut taken = 0;
        for episode in 1..=budget {
            let reset_seed = reset_seed(seed, episode);
            taken += if taken < args.random_steps {
                warm_up_episode(
                    &mut env,
                    &mut agent,
                    reset_seed,
                    taken,
                    args.random_steps,
                    &mut warm,
                )
            } else {
                run_episode(&mut env, &mut agent, reset_seed, true).unwrap().len()
            };
            if !eval_at.contains(&episode) {
                continue;
            }
            // Scoring ends episodes, which decays a learner's noise: score copies.
            let (saved, optimal) = evaluate::<E, _>(&mut agent.actor());
            let (last, _) = evaluate::<E, _>(&mut agent.clone());
            for (policy, score) in [("saved", saved), ("last", last)] {
                let g = gap(score, optimal);
                writeln!(
                    out,
                    "{},{},{seed},{episode},{policy},{score:?},{optimal:?},{g:?}",
                    args.label,
                    E::NAME
                )
                .unwrap();
            }
            eprintln!(
                "{} {} seed {seed} episode {episode}: saved {:.1} %, last {:.1} % short",
                args.label,
                E::NAME,
                100.0 * gap(saved, optimal),
                100.0 * gap(last, optimal)
            );
        }
    }
}

fn report(inputs: &[PathBuf]) {
    // One gap per (task, label, episode, policy, seed): a run repeated gives the same row.
    let mut rows: BTreeMap<(String, String, u64, String, u64), f64> = BTreeMap::new();
    for path in inputs {
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
        for line in text.lines().skip(1).filter(|l| !l.is_empty()) {
            let f: Vec<&str> = line.split(',').collect();
            let number = |i: usize| f[i].parse::<u64>().unwrap_or_else(|e| panic!("{line}: {e}"));
            let key = (f[1].to_string(), f[0].to_string(), number(3), f[4].to_string(), number(2));
            rows.entry(key).or_insert_with(|| f[7].parse().unwrap());
        }
    }
    let mut gaps: BTreeMap<(String, String, u64, String), Vec<f64>> = BTreeMap::new();
    for ((task, label, episode, policy, _), g) in rows {
        gaps.entry((task, label, episode, policy)).or_default().push(g);
    }
    println!("| task | label | episode | policy | seeds | median gap | mean gap | within 10 % |");
    println!("|---|---|---|---|---|---|---|---|");
    for ((task, label, episode, policy), mut g) in gaps {
        g.sort_by(f64::total_cmp);
        let n = g.len();
        let median = if n % 2 == 1 { g[n / 2] } else { 0.5 * (g[n / 2 - 1] + g[n / 2]) };
        let mean = g.iter().sum::<f64>() / n as f64;
        let within = g.iter().filter(|&&x| x <= 0.10).count();
        println!(
            "| {task} | {label} | {episode} | {policy} | {n} | {:.1} % | {:.1} % | {within}/{n} |",
            100.0 * median,
            100.0 * mean
        );
    }
}

fn main() {
    match Cli::parse().command {
        Command::Run(args) => match args.task {
            Task::PointMass => run::<PointMass>(&args),
            Task::Lqr => run::<Regulator>(&args),
        },
        Command::Report { inputs } => report(&inputs),
    }
}
