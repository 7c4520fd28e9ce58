//! The adaptive numerics of a live settled step against the plain per-period loop
//! (docs/model.md §3.2, "Numerics"): the same episodes run both ways, compared episode by
//! episode. Shared by `tests/live_steps.rs` (a few episodes per controller) and
//! `examples/live_agreement.rs` (the measurement: hundreds).

use pegrl::config::kind::ExperimentKind;
use pegrl::config::{ExperimentConfig, overlay};
use pegrl::env::peg::ContactSampling;
use pegrl::experiment;
use pegrl::store::Policy;
use pegrl::store::record::EpisodeRecord;
use rayon::prelude::*;

/// One controller: Table 1's constant, a constant stiffness, the fuzzy controller, or a saved
/// policy trained on the default.
pub struct Case {
    pub label: &'static str,
    pub kind: ExperimentKind,
    pub stiffness: [f64; 3],
    pub policy: Option<Policy>,
}

/// The default configuration of `kind`, `episodes` episodes of run seed `seed`, the contact
/// sampled as `sampling`.
fn config(
    kind: ExperimentKind,
    episodes: usize,
    seed: u64,
    sampling: ContactSampling,
) -> ExperimentConfig {
    let mut cfg = overlay::resolve(Some(kind), None).unwrap();
    cfg.run.episodes = episodes;
    cfg.run.seed = seed;
    cfg.control.contact_sampling = sampling;
    cfg.validate("<agreement>").unwrap();
    cfg
}

/// A policy of `kind` (position or ddpg) trained on the default for its experiment's
/// episodes, with run seed `seed`.
pub fn trained(kind: ExperimentKind, seed: u64) -> Policy {
    let mut cfg = overlay::resolve(Some(kind), None).unwrap();
    cfg.run.seed = seed;
    experiment::run(&cfg, &mut |_, _| {}).unwrap().policy.expect("a learner saves a policy")
}

/// The five controllers of issue 27's agreement test: K = 1, K = 0.1, the fuzzy controller,
/// a position-control Q-table and a DDPG actor, each trained on the default.
pub fn cases() -> Vec<Case> {
    vec![
        Case { label: "K = 1", kind: ExperimentKind::Constant, stiffness: [1.0; 3], policy: None },
        Case {
            label: "K = 0.1",
            kind: ExperimentKind::Constant,
            stiffness: [0.1; 3],
            policy: None,
        },
        Case { label: "fuzzy", kind: ExperimentKind::Fuzzy, stiffness: [1.0; 3], policy: None },
        Case {
            label: "position (saved)",
            kind: ExperimentKind::Position,
            stiffness: [1.0; 3],
            policy: Some(trained(ExperimentKind::Position, 7)),
        },
        Case {
            label: "DDPG (saved)",
            kind: ExperimentKind::Ddpg,
            stiffness: [1.0; 3],
            policy: Some(trained(ExperimentKind::Ddpg, 7)),
        },
    ]
}

/// The episodes of `case`, `n` of run seed `seed`, sampled as `sampling`.
pub fn episodes(case: &Case, n: usize, seed: u64, sampling: ContactSampling) -> Vec<EpisodeRecord> {
    let mut cfg = config(case.kind, n, seed, sampling);
    cfg.constant.stiffness = case.stiffness;
    match &case.policy {
        Some(policy) => experiment::evaluate(&cfg, policy, &mut |_, _| {}).unwrap().episodes,
        None => experiment::run(&cfg, &mut |_, _| {}).unwrap().episodes,
    }
}

/// How the two numerics compared over the cases.
#[derive(Debug, Default)]
pub struct Agreement {
    /// Episodes compared.
    pub compared: usize,
    /// … that ended the same way after the same number of steps.
    pub same_end: usize,
    /// … and at depths within 0.05 mm.
    pub same_depth: usize,
    /// Per case: (label, compared, same end, same depth).
    pub per_case: Vec<(&'static str, usize, usize, usize)>,
    /// The episodes that differ, described.
    pub misses: Vec<String>,
}

/// Run every case `n` episodes (run seed `seed`) both ways, the plain loop and `fast`, in
/// parallel, and compare.
pub fn compare(cases: &[Case], n: usize, seed: u64, fast: ContactSampling) -> Agreement {
    let runs: Vec<(usize, Vec<EpisodeRecord>, Vec<EpisodeRecord>)> = cases
        .par_iter()
        .enumerate()
        .map(|(i, case)| {
            let (plain, adaptive) = rayon::join(
                || episodes(case, n, seed, ContactSampling::EveryCycle),
                || episodes(case, n, seed, fast),
            );
            (i, plain, adaptive)
        })
        .collect();
    let mut a = Agreement::default();
    for (i, plain, adaptive) in runs {
        let (mut end, mut depth) = (0, 0);
        for (p, q) in plain.iter().zip(&adaptive) {
            let same_end = (p.outcome, p.steps) == (q.outcome, q.steps);
            let same_depth = same_end && (p.depth_mm - q.depth_mm).abs() <= 0.05;
            end += usize::from(same_end);
            depth += usize::from(same_depth);
            if !same_depth {
                a.misses.push(format!(
                    "{} episode {}: plain {:?} in {} steps at {:.3} mm, adaptive {:?} in {} at {:.3} mm",
                    cases[i].label, p.episode, p.outcome, p.steps, p.depth_mm, q.outcome, q.steps,
                    q.depth_mm
                ));
            }
        }
        a.compared += plain.len();
        a.same_end += end;
        a.same_depth += depth;
        a.per_case.push((cases[i].label, plain.len(), end, depth));
    }
    a
}
