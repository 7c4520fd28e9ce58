//! One experiment run end to end: the episode loop of a training run or of a saved policy's
//! greedy evaluation, and the run folder it writes (`config.toml`, `episodes.csv`,
//! `steps.csv`, the paper-style figure, the saved policy, the trace of one episode when
//! asked, then `DONE`).

use crate::agents::ddpg::Ddpg;
use crate::agents::sarsa::{QTable, Sarsa};
use crate::config::ExperimentConfig;
use crate::config::envs::{
    PegTask, continuous_env, depth_bins_env, discrete_values, labels, peg_env,
};
use crate::config::eval_config;
use crate::config::kind::ExperimentKind;
use crate::env::peg::{CycleRecord, PegAction, PegInfo, StepEnd};
use crate::env::runner::{ConstantAgent, run_episode};
use crate::env::tasks::{DepthBins, FuzzyAgent};
use crate::env::{Agent, Outcome, Step};
use crate::error::{Error, Result};
use crate::experiment::plot;
use crate::fuzzy::controller::FuzzyStiffness;
use crate::io::{create_dir_all, write_atomic};
use crate::seeding::{self, Stream};
use crate::store::claim::{self, claim_evaluation_beside};
use crate::store::layout::{
    CONFIG, DONE, EPISODES, FIGURE_STEM, FolderKind, SCHEDULE_FIGURE, STEPS, TRACE, TRACE_FIGURE,
};
use crate::store::manifest;
use crate::store::policy::{Policy, check_policy, policy_sha256};
use crate::store::record::{
    EpisodeRecord, StepRecord, TraceRecord, write_episodes, write_steps, write_trace,
};
use std::path::Path;

/// What a finished run produced.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// One record per episode.
    pub episodes: Vec<EpisodeRecord>,
    /// One record per adjustment step.
    pub steps: Vec<StepRecord>,
    /// The learned policy, when the experiment learns.
    pub policy: Option<Policy>,
    /// One record per inner cycle of the traced episode ([`run_traced`]); empty when no
    /// episode was traced.
    pub trace: Vec<TraceRecord>,
}

impl RunResult {
    /// Episodes that succeeded.
    pub fn successes(&self) -> usize {
        self.episodes.iter().filter(|e| e.success).count()
    }
}

/// Progress of a run: called after each episode with (episodes done, successes so far).
pub type Progress<'a> = &'a mut dyn FnMut(usize, usize);

/// Turn the steps of one episode into rows.
fn records(
    episode: usize,
    steps: &[Step<impl Clone, PegInfo>],
) -> (EpisodeRecord, Vec<StepRecord>) {
    let mut rows = Vec::with_capacity(steps.len());
    let mut total = 0.0;
    let mut max_force: f64 = 0.0;
    for s in steps {
        total += s.reward;
        max_force = max_force.max(s.info.max_force_n);
        let w = &s.info.wrench;
        let [k1, k2, k3, dx_mm] = StepRecord::action_columns(&s.info.action);
        rows.push(StepRecord {
            episode,
            step: s.info.step,
            depth_mm: s.info.depth_mm,
            fx: w.force.x,
            fy: w.force.y,
            fz: w.force.z,
            mx: w.torque.x,
            my: w.torque.y,
            theta_x_deg: s.info.tilt.0.to_degrees(),
            theta_y_deg: s.info.tilt.1.to_degrees(),
            k1,
            k2,
            k3,
            dx_mm,
            reward: s.reward,
            duration_s: s.info.duration_s,
            settled: s.info.settled,
        });
    }
    let last = steps.last().expect("an episode has at least one step");
    let outcome = last.info.outcome.unwrap_or(Outcome::StepLimit);
    let record = EpisodeRecord {
        episode,
        reward: total,
        steps: steps.len(),
        depth_mm: last.info.depth_mm,
        success: outcome == Outcome::Success,
        max_force_n: max_force,
        outcome,
    };
    (record, rows)
}

/// The rows of `trace.csv` of episode `episode` from its inner cycles `cycles`, in order;
/// `period` is the inner period, s. The episode's time counts the cycles of every step so
/// far, so that it is the steps' durations end to end, as `steps.csv` gives them.
fn trace_rows(episode: usize, cycles: &[CycleRecord], period: f64) -> Vec<TraceRecord> {
    let mut before = 0;
    let mut current = (0, 0);
    cycles
        .iter()
        .map(|c| {
            if c.step != current.0 {
                before += current.1;
                current = (c.step, 0);
            }
            current.1 = c.cycle;
            let [vx, vy, vz, _, _] = c.robot_velocity;
            TraceRecord {
                episode,
                step: c.step,
                cycle: c.cycle,
                time_s: c.time_s,
                t_s: (before + c.cycle) as f64 * period,
                depth_mm: c.depth_mm,
                fx_n: c.force_n[0],
                fy_n: c.force_n[1],
                fz_n: c.force_n[2],
                mx_nm: c.torque_nm[0],
                my_nm: c.torque_nm[1],
                command_x_mm: c.command[0],
                command_y_mm: c.command[1],
                command_z_mm: c.command[2],
                command_rx_deg: c.command[3].to_degrees(),
                command_ry_deg: c.command[4].to_degrees(),
                robot_x_mm: c.robot[0],
                robot_y_mm: c.robot[1],
                robot_z_mm: c.robot[2],
                robot_rx_deg: c.robot[3].to_degrees(),
                robot_ry_deg: c.robot[4].to_degrees(),
                robot_speed_mm_s: (vx * vx + vy * vy + vz * vz).sqrt(),
                contact_points: c.contact_points,
                evaluated: c.evaluated,
            }
        })
        .collect()
}

/// `Ok` when `trace_episode`, if any, is an episode of a run of `episodes` (from 1).
///
/// # Errors
/// [`Error::Argument`] `trace_episode`, naming the range.
pub fn check_trace_episode(trace_episode: Option<usize>, episodes: usize) -> Result<()> {
    match trace_episode {
        Some(k) if !(1..=episodes).contains(&k) => Err(Error::argument(
            "trace_episode",
            format!(
                "episode {k} is not an episode of this run: must be in 1..={episodes} (episodes \
                 count from 1)"
            ),
        )),
        _ => Ok(()),
    }
}

/// Run `agent` for `episodes` episodes on `env`, episode k starting from the seed
/// `seeding::derive(seed, InitialPose, k)`, recording the inner cycles of episode `trace`
/// (from 1) if any. Recording only copies what the inner loop computes, so the episodes are
/// the same with or without it.
fn drive<E, A>(
    env: &mut E,
    agent: &mut A,
    (episodes, seed, train): (usize, u64, bool),
    trace: Option<usize>,
    progress: Progress<'_>,
) -> Result<(Vec<EpisodeRecord>, Vec<StepRecord>, Vec<TraceRecord>)>
where
    E: PegTask,
    A: Agent<E>,
{
    let mut eps = Vec::with_capacity(episodes);
    let mut rows = Vec::new();
    let mut traced = Vec::new();
    let mut successes = 0;
    for k in 0..episodes {
        let tracing = trace == Some(k + 1);
        if tracing {
            env.peg().record_cycles(true);
        }
        let start = seeding::derive(seed, Stream::InitialPose, k as u64);
        // Where a NaN first appears, it stops the run: nothing non-finite is learned from,
        // recorded or saved.
        let steps = run_episode(env, agent, start, train).map_err(|e| {
            let what = if train { "training" } else { "the evaluation" };
            Error::Other(format!(
                "{what} stopped in episode {}, {e}; nothing was written (a NaN action comes \
                 from a diverged learner or a network whose activations overflow)",
                k + 1
            ))
        })?;
        if tracing {
            let cycles = env.peg().take_trace();
            env.peg().record_cycles(false);
            let period = env.peg().config().control.translation.period_s;
            traced = trace_rows(k + 1, &cycles, period);
        }
        let (record, mut step_rows) = records(k + 1, &steps);
        successes += usize::from(record.success);
        eps.push(record);
        rows.append(&mut step_rows);
        progress(k + 1, successes);
    }
    Ok((eps, rows, traced))
}

/// Run the experiment described by `config` (validated), training where it learns.
pub fn run(config: &ExperimentConfig, progress: Progress<'_>) -> Result<RunResult> {
    run_traced(config, None, progress)
}

/// [`run`], recording every inner cycle of episode `trace_episode` (from 1) into
/// [`RunResult::trace`]. The episodes are those of [`run`], bit for bit.
///
/// # Errors
/// What [`check_trace_episode`] refuses, before any episode runs; what [`run`] fails with.
pub fn run_traced(
    config: &ExperimentConfig,
    trace_episode: Option<usize>,
    progress: Progress<'_>,
) -> Result<RunResult> {
    check_trace_episode(trace_episode, config.run.episodes)?;
    let seed = config.run.seed;
    let how = (config.run.episodes, seed, true);
    let trace = trace_episode;
    match config.run.experiment {
        ExperimentKind::Constant => {
            let mut env = peg_env(config)?;
            let [k_xy, k_z, k_rot] = config.constant.stiffness;
            let mut agent = ConstantAgent(PegAction::Stiffness { k_xy, k_z, k_rot });
            let (episodes, steps, trace) = drive(&mut env, &mut agent, how, trace, progress)?;
            Ok(RunResult { episodes, steps, policy: None, trace })
        }
        ExperimentKind::Fuzzy => {
            let mut env = peg_env(config)?;
            let mut agent = FuzzyAgent(FuzzyStiffness::new(config.fuzzy.clone()));
            let (episodes, steps, trace) = drive(&mut env, &mut agent, how, trace, progress)?;
            Ok(RunResult { episodes, steps, policy: None, trace })
        }
        kind @ (ExperimentKind::Sarsa | ExperimentKind::Position) => {
            let bins = &config.discrete.depth_bins_mm;
            let (values, _) = discrete_values(config);
            let mut env = depth_bins_env(config, bins.clone(), values)?;
            let mut table = QTable::with_labels(labels(bins), labels(values))?;
            table.set_meta("experiment", kind.name())?;
            let mut agent = Sarsa::from_table(table, config.sarsa.clone(), seed);
            let (episodes, steps, trace) = drive(&mut env, &mut agent, how, trace, progress)?;
            let policy = Some(Policy::QTable(agent.into_table()));
            Ok(RunResult { episodes, steps, policy, trace })
        }
        ExperimentKind::Ddpg => {
            let mut env = continuous_env(config)?;
            let mut agent = Ddpg::for_env(&env, &config.ddpg, seed)?;
            let (episodes, steps, trace) = drive(&mut env, &mut agent, how, trace, progress)?;
            let policy = Some(Policy::Actor(Box::new(agent.actor())));
            Ok(RunResult { episodes, steps, policy, trace })
        }
    }
}

/// Evaluate a saved policy greedily (no exploration, no learning) under `config`'s task.
/// `config.run.experiment` is the experiment the policy was trained in: it chooses the
/// environment, and a Q-table must have been saved by that experiment.
pub fn evaluate(
    config: &ExperimentConfig,
    policy: &Policy,
    progress: Progress<'_>,
) -> Result<RunResult> {
    check_policy(policy, config)?;
    let seed = config.run.seed;
    let result = match policy {
        Policy::QTable(table) => {
            let mut env = qtable_env(config, table)?;
            let mut agent = Sarsa::from_table(table.clone(), config.sarsa.clone(), seed);
            let how = (config.run.episodes, seed, false);
            let (episodes, steps, trace) = drive(&mut env, &mut agent, how, None, progress)?;
            RunResult { episodes, steps, policy: Some(Policy::QTable(agent.into_table())), trace }
        }
        Policy::Actor(actor) => {
            let mut env = continuous_env(config)?;
            let mut agent = (**actor).clone();
            let how = (config.run.episodes, seed, false);
            let (episodes, steps, trace) = drive(&mut env, &mut agent, how, None, progress)?;
            RunResult { episodes, steps, policy: Some(Policy::Actor(Box::new(agent))), trace }
        }
    };
    refuse_non_finite(&result.episodes)?;
    Ok(result)
}

/// The depth-state view a Q-table acts on under `config`: its own depth bins and actions,
/// read from its labels.
pub(crate) fn qtable_env(config: &ExperimentConfig, table: &QTable) -> Result<DepthBins> {
    let parse = |labels: &[String], what: &str| -> Result<Vec<f64>> {
        labels
            .iter()
            .map(|l| {
                l.parse::<f64>().map_err(|_| {
                    Error::Other(format!("Q-table {what} label `{l}` is not a number"))
                })
            })
            .collect()
    };
    let bins = parse(table.state_labels(), "state")?;
    let values = parse(table.action_labels(), "action")?;
    depth_bins_env(config, bins, &values)
}

/// A finite policy can still overflow (an actor with weights near f32::MAX gives NaN
/// actions): such an evaluation is refused rather than written as a finished run.
fn refuse_non_finite(episodes: &[EpisodeRecord]) -> Result<()> {
    let bad = |e: &&EpisodeRecord| {
        !e.reward.is_finite() || !e.max_force_n.is_finite() || !e.depth_mm.is_finite()
    };
    match episodes.iter().find(bad) {
        None => Ok(()),
        Some(e) => Err(Error::Other(format!(
            "the policy gave a non-finite result in episode {} (reward {}, depth {} mm, \
             largest force {} N): it is not a usable policy",
            e.episode, e.reward, e.depth_mm, e.max_force_n
        ))),
    }
}

/// [`evaluate`] `policy` under `config` and write the result to the run folder `out`
/// without a policy file: the evaluated policy is the loaded one, unchanged. `out` is
/// claimed first ([`claim_evaluation_beside`]: a folder it replaces is kept until the new
/// one is whole): a folder holding a training run, files pegrl does
/// not write there, or, unless `replace`, any evaluation but an intact one of the same
/// policy and configuration is refused before any episode runs. `replace` replaces
/// whatever evaluation `out` holds, and only the files pegrl writes there.
pub fn write_evaluation(
    out: &Path,
    config: &ExperimentConfig,
    policy: &Policy,
    progress: Progress<'_>,
    replace: bool,
) -> Result<RunResult> {
    let hash = policy_sha256(policy)?;
    let claimed = claim_evaluation_beside(out, replace, &hash, config)?;
    let dir = claimed.dir();
    crate::io::prepare_out_dir(dir)?;
    let result = RunResult { policy: None, ..evaluate(config, policy, progress)? };
    write_schedule(dir, config, policy, &result)?;
    write_files(dir, config, &result)?;
    manifest::write(dir, FolderKind::Evaluation, Some(hash))?;
    claimed.commit()?;
    Ok(result)
}

/// Write the default evaluation of `policy`, the policy of the run in `dir` configured by
/// `cfg`, into `dir/eval/`, replacing the evaluation there: what a reproduction writes for
/// every learning run, before the run's `DONE`.
pub fn write_default_evaluation(dir: &Path, cfg: &ExperimentConfig, policy: &Policy) -> Result<()> {
    let eval_dir = dir.join(crate::store::layout::EVAL_DIR);
    write_evaluation(&eval_dir, &eval_config(cfg), policy, &mut |_, _| {}, true)?;
    Ok(())
}

/// The "what was learned" figure of a stiffness policy's evaluation: the stiffness chosen
/// against depth along the greedy episodes, with SARSA's greedy stiffness per depth bin
/// from its Q-table. Position control's Q-table moves x and has no schedule.
fn write_schedule(
    out: &Path,
    config: &ExperimentConfig,
    policy: &Policy,
    result: &RunResult,
) -> Result<()> {
    let title = match (policy, config.run.experiment) {
        (Policy::QTable(_), ExperimentKind::Position) => return Ok(()),
        (Policy::QTable(_), _) => "What SARSA learned: greedy stiffness against depth",
        (Policy::Actor(_), _) => "What DDPG learned: K1, K2, K3 against depth",
    };
    let schedule = policy.greedy_schedule(config.geometry.hole_depth_mm);
    plot::schedule_figure(&result.steps, schedule.as_deref(), title, &out.join(SCHEDULE_FIGURE))
}

/// Write a run folder: configuration, CSVs, figure, policy, then the `DONE` manifest
/// ([`manifest::write`]). Every file is written atomically; a folder without `DONE` is
/// incomplete. The folder is expected to be claimed ([`claim::claim`]) by the caller:
/// this writes its own files and removes nothing.
pub fn write_run(dir: &Path, config: &ExperimentConfig, result: &RunResult) -> Result<()> {
    create_dir_all(dir)?;
    write_files(dir, config, result)?;
    let hash = result.policy.as_ref().map(policy_sha256).transpose()?;
    manifest::write(dir, FolderKind::Run, hash)?;
    Ok(())
}

/// [`write_run`] with the default evaluation of the run's saved policy, if it has one,
/// in `dir/eval/` before `DONE`: what a reproduction writes for every job, so that a
/// finished run has it. The run's own files come first, so that a policy that cannot be
/// saved (a diverged learner's) stops the job before any evaluation is written.
pub fn write_run_and_evaluation(
    dir: &Path,
    config: &ExperimentConfig,
    result: &RunResult,
) -> Result<()> {
    create_dir_all(dir)?;
    write_files(dir, config, result)?;
    let hash = match &result.policy {
        Some(policy) => {
            write_default_evaluation(dir, config, policy)?;
            Some(policy_sha256(policy)?)
        }
        None => None,
    };
    manifest::write(dir, FolderKind::Run, hash)?;
    Ok(())
}

/// The files of [`write_run`], without `DONE`.
fn write_files(dir: &Path, config: &ExperimentConfig, result: &RunResult) -> Result<()> {
    if dir.join(DONE).exists() {
        return Err(Error::Other(format!(
            "{} is finished (DONE): a finished folder is never written over",
            dir.display()
        )));
    }
    write_atomic(&dir.join(CONFIG), config.to_toml().as_bytes())?;
    write_episodes(&dir.join(EPISODES), &result.episodes)?;
    write_steps(&dir.join(STEPS), &result.steps)?;
    if let Some(first) = result.trace.first() {
        write_trace(&dir.join(TRACE), &result.trace)?;
        let c = &config.control;
        let protocol = match c.step_end {
            StepEnd::Settled => "settled adjustment steps".to_string(),
            StepEnd::Fixed => format!(
                "fixed slices of {} inner cycles ({} ms)",
                c.inner_cycles,
                c.inner_cycles as f64 * c.translation.period_s * 1e3
            ),
        };
        let title =
            format!("{}, episode {}: {protocol}", config.run.experiment.name(), first.episode);
        let threshold = (c.step_end == StepEnd::Settled).then_some(c.settle.speed_mm_s);
        plot::trace_figure(&result.trace, &title, threshold, &dir.join(TRACE_FIGURE))?;
    }
    plot::episode_figure_with_success_depth(
        &result.episodes,
        config.run.experiment.figure_title(),
        &dir.join(FIGURE_STEM),
        config.task.success_depth_mm,
    )?;
    match &result.policy {
        Some(policy) => policy.save(dir),
        None => Ok(()),
    }
}

/// Claim `out` for a training run ([`claim::claim_beside`], `replace` as asked: a run it
/// replaces stays in place until the new one is whole), run `config`
/// (tracing episode `trace_episode`, if any: [`run_traced`]) and write its run folder:
/// what `pegrl run` does once its configuration is resolved.
pub fn run_into(
    out: &Path,
    config: &ExperimentConfig,
    replace: bool,
    trace_episode: Option<usize>,
    progress: Progress<'_>,
) -> Result<RunResult> {
    check_trace_episode(trace_episode, config.run.episodes)?;
    let claimed = claim::claim_beside(out, FolderKind::Run, replace, None)?;
    crate::io::prepare_out_dir(claimed.dir())?;
    let result = run_traced(config, trace_episode, progress)?;
    write_run(claimed.dir(), config, &result)?;
    claimed.commit()?;
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The experiment of the configuration chooses the environment, and a policy of
    /// another experiment is refused before any episode runs.
    #[test]
    fn a_policy_is_evaluated_only_in_its_own_experiment() {
        let mut table = QTable::with_labels(labels(&[5.0, 30.0]), labels(&[-1.0, 1.0])).unwrap();
        table.set_meta("experiment", "position").unwrap();
        let policy = Policy::QTable(table);
        assert_eq!(policy.kind(), ExperimentKind::Position);
        let mut sarsa = ExperimentConfig::defaults(ExperimentKind::Sarsa);
        sarsa.run.episodes = 1;
        let e = evaluate(&sarsa, &policy, &mut |_, _| {}).unwrap_err().to_string();
        assert!(e.contains("position") && e.contains("sarsa"), "{e}");
        let mut ddpg = ExperimentConfig::defaults(ExperimentKind::Ddpg);
        ddpg.run.episodes = 1;
        assert!(evaluate(&ddpg, &policy, &mut |_, _| {}).is_err());
        let mut position = ExperimentConfig::defaults(ExperimentKind::Position);
        position.run.episodes = 1;
        // The table's states and actions must be the configuration's (check_policy).
        assert!(evaluate(&position, &policy, &mut |_, _| {}).is_err());
        position.discrete.depth_bins_mm = vec![5.0, 30.0];
        position.discrete.position_actions_mm = vec![-1.0, 1.0];
        let result = evaluate(&position, &policy, &mut |_, _| {}).unwrap();
        assert_eq!(result.episodes.len(), 1);
        assert!(
            result.steps.iter().all(|s| matches!(
                s.action(),
                Some(PegAction::PositionX { dx_mm }) if dx_mm == -1.0 || dx_mm == 1.0
            )),
            "{:?}",
            result.steps[0]
        );
    }

    #[test]
    fn the_successes_are_the_episodes_that_succeeded() {
        let result = |steps: &[usize]| RunResult {
            episodes: steps
                .iter()
                .enumerate()
                .map(|(i, &s)| EpisodeRecord {
                    episode: i + 1,
                    reward: 0.0,
                    steps: s,
                    depth_mm: 0.0,
                    success: s < 5,
                    max_force_n: 0.0,
                    outcome: if s < 5 { Outcome::Success } else { Outcome::StepLimit },
                })
                .collect(),
            steps: Vec::new(),
            policy: None,
            trace: Vec::new(),
        };
        assert_eq!(result(&[9, 1, 4]).successes(), 2);
        assert_eq!(result(&[]).successes(), 0);
    }
}
