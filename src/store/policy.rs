//! Saved policies: a SARSA Q-table or a DDPG actor, read and checked as docs/file-formats.md
//! says, fitted to the configuration they run under, written, and named by their content.

use crate::agents::ddpg::{ACTOR_FORMAT, Actor};
use crate::agents::sarsa::QTable;
use crate::config::ExperimentConfig;
use crate::config::envs::{continuous_env, discrete_values};
use crate::config::kind::ExperimentKind;
use crate::env::Environment;
use crate::error::{Error, Result};
use crate::io::write_atomic;
use crate::store::layout::{ACTOR_FILE, EPISODES, QTABLE_FILE, STEPS};
use crate::store::manifest::{self, Trust, sha256_hex};
use std::path::{Path, PathBuf};

/// A learned policy, ready to save.
#[derive(Debug, Clone)]
pub enum Policy {
    /// A SARSA Q-table (position or sarsa experiment).
    QTable(QTable),
    /// A DDPG actor.
    Actor(Box<Actor>),
}

impl Policy {
    /// The experiment that saved the policy: a Q-table's `meta.experiment` (sarsa when it
    /// has none), ddpg for an actor. [`parse_policy`] refuses a Q-table of any other.
    pub fn kind(&self) -> ExperimentKind {
        match self {
            Policy::QTable(t) => match t.meta_value("experiment") {
                Some("position") => ExperimentKind::Position,
                _ => ExperimentKind::Sarsa,
            },
            Policy::Actor(_) => ExperimentKind::Ddpg,
        }
    }

    /// The policy's text, as its file holds it.
    pub fn to_text(&self) -> Result<String> {
        match self {
            Policy::QTable(t) => Ok(t.to_text()),
            Policy::Actor(a) => a.to_text(),
        }
    }

    /// Write the policy into the run folder `dir`, under its file name ([`policy_path`]).
    pub fn save(&self, dir: &Path) -> Result<()> {
        match self {
            Policy::QTable(t) => t.save(&dir.join(QTABLE_FILE)),
            Policy::Actor(a) => write_atomic(&dir.join(ACTOR_FILE), a.to_text()?.as_bytes()),
        }
    }

    /// What a stiffness policy learned, for its schedule figure: SARSA's greedy stiffness
    /// per depth bin, the last bin drawn to the hole's depth `hole_depth_mm`, each marked
    /// with whether training visited it. `None` for an actor (its stiffness is no function of depth
    /// alone) and for position control's Q-table (it moves x, and has no schedule).
    pub fn greedy_schedule(&self, hole_depth_mm: f64) -> Option<Vec<ScheduleBin>> {
        let Policy::QTable(table) = self else { return None };
        if self.kind() == ExperimentKind::Position {
            return None;
        }
        // State i holds the depths in (edge i−1, edge i] (crate::env::tasks::depth_state);
        // the first starts at the mouth, and the last also holds everything deeper, drawn
        // to the floor.
        let number = |l: &String| l.parse::<f64>().unwrap_or(f64::NAN);
        let edges: Vec<f64> = table.state_labels().iter().map(number).collect();
        let bins = edges
            .iter()
            .enumerate()
            .map(|(i, &edge)| ScheduleBin {
                from_mm: if i == 0 { 0.0 } else { edges[i - 1] },
                to_mm: if i + 1 == edges.len() { hole_depth_mm.max(edge) } else { edge },
                stiffness: number(&table.action_labels()[table.greedy(i)]),
                // SARSA starts every value at 0 and changes a state's values only when it
                // visits it: a row still all 0 was never visited, and its "greedy" action
                // is the first one by a tie, not something learned.
                learned: table.row(i).iter().any(|&q| q != 0.0),
            })
            .collect();
        Some(bins)
    }
}

/// One depth bin of a SARSA stiffness table's greedy schedule ([`Policy::greedy_schedule`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScheduleBin {
    /// Its shallow end, mm.
    pub from_mm: f64,
    /// Its deep end, mm.
    pub to_mm: f64,
    /// The greedy stiffness there.
    pub stiffness: f64,
    /// Whether training ever visited it: `false` for a row still at its initial values.
    pub learned: bool,
}

/// SHA-256 of a policy's text, as its file holds it: what names the policy of an
/// evaluation in its manifest.
pub fn policy_sha256(policy: &Policy) -> Result<String> {
    Ok(sha256_hex(policy.to_text()?.as_bytes()))
}

/// The saved policy in a run folder of `kind`: `policy.qtable` (position, SARSA),
/// `actor.txt` (DDPG), none for the experiments that do not learn.
pub fn policy_path(dir: &Path, kind: ExperimentKind) -> Option<PathBuf> {
    match kind {
        ExperimentKind::Position | ExperimentKind::Sarsa => Some(dir.join(QTABLE_FILE)),
        ExperimentKind::Ddpg => Some(dir.join(ACTOR_FILE)),
        ExperimentKind::Constant | ExperimentKind::Fuzzy => None,
    }
}

/// Load a policy: a Q-table file, a DDPG actor file, or a run folder holding either
/// (`policy.qtable` or `actor.txt`), checked as [`parse_policy`] checks it.
pub fn load_policy(path: &Path) -> Result<Policy> {
    let file = if path.is_dir() {
        let found =
            [QTABLE_FILE, ACTOR_FILE].map(|f| path.join(f)).into_iter().find(|p| p.exists());
        found.ok_or_else(|| {
            Error::io(
                path,
                std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    format!("a folder without a saved policy ({QTABLE_FILE} or {ACTOR_FILE})"),
                ),
            )
        })?
    } else {
        path.to_path_buf()
    };
    if !file.exists() {
        return Err(Error::io(
            &file,
            std::io::Error::new(std::io::ErrorKind::NotFound, "no such policy file"),
        ));
    }
    let text = std::fs::read_to_string(&file).map_err(|e| Error::io(&file, e))?;
    parse_policy(&text, &file)
}

/// The folder that holds the policy `path` names (a run folder, or a policy file's folder;
/// empty for a file named without one, in the current folder).
pub fn policy_folder(path: &Path) -> PathBuf {
    if path.is_dir() {
        return path.to_path_buf();
    }
    path.parent().map(PathBuf::from).unwrap_or_default()
}

/// `Ok` when the run folder that holds the policy `path` names may be evaluated: a
/// finished run whose files match its manifest, or a folder that is no run of pegrl's (a
/// policy file kept on its own, perhaps with a `config.toml` written for it). Refused: a
/// run whose manifest fails (an edited `config.toml`, a swapped policy, a truncated
/// `episodes.csv`, a `DONE` that is not a manifest, an empty one included), and an
/// unfinished run (its episodes recorded, no `DONE`: interrupted, or still running). An
/// evaluation of either would be a result no one can trust, under a configuration or of a
/// policy its run never had.
pub fn check_policy_folder(path: &Path) -> Result<()> {
    let dir = match policy_folder(path) {
        d if d.as_os_str().is_empty() => PathBuf::from("."),
        d => d,
    };
    match manifest::trust(&dir) {
        Trust::Intact(_) => Ok(()),
        Trust::Damaged(why) => Err(Error::refused(
            format!(
                "{} fails its manifest ({why}): its policy and configuration are not the ones \
                 its run wrote, so it is not evaluated; run it again, or evaluate a policy file \
                 kept outside any run folder",
                dir.display()
            ),
            None,
        )),
        Trust::Unfinished if [EPISODES, STEPS].iter().any(|f| dir.join(f).exists()) => {
            Err(Error::refused(
                format!(
                    "{} is an unfinished training run (its episodes are recorded, but it has no \
                     DONE: it was interrupted, or is still running), so its policy is not \
                     evaluated; finish the run first",
                    dir.display()
                ),
                None,
            ))
        }
        Trust::Unfinished => Ok(()),
    }
}

/// Parse a saved policy (a Q-table or an actor file) from its text; `path` only names the
/// file in errors.
///
/// Beyond each format's own checks (`agents::sarsa::qtable`, `agents::ddpg`), a Q-table
/// must be one of an experiment that saves one: `meta.experiment`, when present, is
/// `position` or `sarsa`; its state labels are depth edges in mm, finite and strictly
/// increasing (the rule of `discrete.depth_bins_mm`); its action labels are finite numbers,
/// and stiffnesses (sarsa, the default) are > 0. An actor's action bounds are finite.
/// Whether the policy fits a configuration is [`check_policy`]'s question.
///
/// # Errors
/// [`Error::Format`] naming `path` and the field.
pub fn parse_policy(text: &str, path: &Path) -> Result<Policy> {
    if text.trim().is_empty() {
        // Named after what the file's name says it should be, not after every format.
        let qtable = "a pegrl-qtable file (the Q-table SARSA saves as policy.qtable)";
        let actor = "a pegrl-ddpg-actor file (the actor DDPG saves as actor.txt)";
        let wanted = match path.file_name().and_then(|n| n.to_str()) {
            Some(n) if n.ends_with(".qtable") => qtable.to_string(),
            Some(ACTOR_FILE) => actor.to_string(),
            _ => format!("a saved policy: {qtable} or {actor}"),
        };
        return Err(Error::format(
            path,
            format!("the file is empty ({} bytes); expected {wanted}", text.len()),
        ));
    }
    let format = crate::agents::policy_format(text, path)?;
    let holds = kind_of(format);
    let parsed =
        if format == ACTOR_FORMAT { parse_actor(text, path) } else { parse_qtable(text, path) };
    let policy =
        parsed.map_err(|e| other_body(text, holds).map_or(e, |body| Error::format(path, body)))?;
    // The name says which policy a run folder holds (docs/run-folders.md): a Q-table in
    // `actor.txt` would be evaluated as what the folder does not hold.
    match kind_named(path) {
        Some(named) if named.format != holds.format => Err(Error::format(
            path,
            format!(
                "holds {} ({}), but a file named {} holds {} ({}): save the {} as {}",
                holds.what,
                holds.format,
                named.name,
                named.what,
                named.format,
                holds.short,
                holds.name
            ),
        )),
        _ => Ok(policy),
    }
}

/// A kind of saved policy: its `format`, what it is, its file name in a run folder and the
/// fields only it has.
struct PolicyKind {
    format: &'static str,
    what: &'static str,
    short: &'static str,
    name: &'static str,
    fields: [&'static str; 3],
}

/// The saved policies.
const KINDS: [PolicyKind; 2] = [
    PolicyKind {
        format: crate::agents::sarsa::QTABLE_FORMAT,
        what: "a SARSA Q-table",
        short: "Q-table",
        name: QTABLE_FILE,
        fields: ["state_labels", "action_labels", "q"],
    },
    PolicyKind {
        format: ACTOR_FORMAT,
        what: "a DDPG actor",
        short: "actor",
        name: ACTOR_FILE,
        fields: ["action_low", "action_high", "network"],
    },
];

/// The kind of `format`, one of [`KINDS`]' (as `policy_format` returns it).
fn kind_of(format: &str) -> &'static PolicyKind {
    KINDS.iter().find(|k| k.format == format).unwrap_or(&KINDS[0])
}

/// The kind a file's name says it holds: `actor.txt`, or a name ending in `.qtable`.
fn kind_named(path: &Path) -> Option<&'static PolicyKind> {
    let name = path.file_name()?.to_str()?;
    KINDS.iter().find(|k| match k.format {
        ACTOR_FORMAT => name == ACTOR_FILE,
        _ => name.ends_with(".qtable"),
    })
}

/// When `text`, whose `format` says `declared`, failed to parse and its fields are another
/// kind's, what it holds: "missing field `meta`" would send the reader to the wrong field.
fn other_body(text: &str, declared: &PolicyKind) -> Option<String> {
    let value: serde_json::Value = serde_json::from_str(text).ok()?;
    let object = value.as_object()?;
    let body = KINDS.iter().find(|k| {
        k.format != declared.format && k.fields.iter().any(|f| object.contains_key(*f))
    })?;
    let found: Vec<&str> =
        body.fields.iter().copied().filter(|f| object.contains_key(*f)).collect();
    Some(format!(
        "field `format` says {} ({}), but the fields {} are those of {} ({}): the file holds \
         {} with the format of {}",
        declared.format,
        declared.what,
        found.join(", "),
        body.what,
        body.format,
        body.what,
        declared.what
    ))
}

fn parse_actor(text: &str, path: &Path) -> Result<Policy> {
    let actor = Actor::from_text(text, path).map_err(|e| match beyond_single_precision(text) {
        Some((field, v)) if e.to_string().contains("number out of range") => Error::format(
            path,
            format!(
                "field `{field}`: {v:e} is beyond the single precision the network runs in: \
                 every weight and bias must lie within ±{:e}",
                f32::MAX
            ),
        ),
        _ => e,
    })?;
    for (name, bounds) in [("action_low", actor.action_low()), ("action_high", actor.action_high())]
    {
        if let Some(i) = bounds.iter().position(|b| !b.is_finite()) {
            return Err(Error::format(
                path,
                format!("field `{name}[{i}]`: {} is not a finite stiffness", bounds[i]),
            ));
        }
    }
    Ok(Policy::Actor(Box::new(actor)))
}

/// The first weight or bias of an actor file's network beyond `f32` (a valid `f64`, such as
/// 5e299), with its field: what serde's reading of the network's `f32` numbers refuses only
/// as "number out of range at line 1 column 216".
fn beyond_single_precision(text: &str) -> Option<(String, f64)> {
    let value: serde_json::Value = serde_json::from_str(text).ok()?;
    let beyond = |x: &serde_json::Value| x.as_f64().filter(|v| v.abs() > f64::from(f32::MAX));
    let layers = value.get("network")?.get("layers")?.as_array()?;
    for (i, layer) in layers.iter().enumerate() {
        let rows = layer.get("weights").and_then(|w| w.as_array()).into_iter().flatten();
        for (r, row) in rows.enumerate() {
            for (c, x) in row.as_array().into_iter().flatten().enumerate() {
                if let Some(v) = beyond(x) {
                    return Some((format!("network.layers[{i}].weights[{r}][{c}]"), v));
                }
            }
        }
        let bias = layer.get("bias").and_then(|b| b.as_array()).into_iter().flatten();
        for (o, x) in bias.enumerate() {
            if let Some(v) = beyond(x) {
                return Some((format!("network.layers[{i}].bias[{o}]"), v));
            }
        }
    }
    None
}

fn parse_qtable(text: &str, path: &Path) -> Result<Policy> {
    let table = QTable::parse(text, path)?;
    let kind = match table.meta_value("experiment") {
        None => ExperimentKind::Sarsa,
        Some(name) => match name.parse::<ExperimentKind>() {
            Ok(kind @ (ExperimentKind::Sarsa | ExperimentKind::Position)) => kind,
            _ => {
                return Err(Error::format(
                    path,
                    format!(
                        "field `meta.experiment`: `{name}` does not save a Q-table; a Q-table is \
                         the policy of position or sarsa"
                    ),
                ));
            }
        },
    };
    let bins = finite_labels(path, "state_labels", table.state_labels())?;
    if let Some(i) = bins.windows(2).position(|w| w[0] >= w[1]) {
        return Err(Error::format(
            path,
            format!(
                "field `state_labels[{}]`: the depth edges (mm) must be strictly increasing, \
                 got {} after {}",
                i + 1,
                bins[i + 1],
                bins[i]
            ),
        ));
    }
    let values = finite_labels(path, "action_labels", table.action_labels())?;
    if kind == ExperimentKind::Sarsa
        && let Some(i) = values.iter().position(|&k| k <= 0.0)
    {
        return Err(Error::format(
            path,
            format!(
                "field `action_labels[{i}]`: a sarsa action is a stiffness in N/mm and must be \
                 > 0, got {}",
                values[i]
            ),
        ));
    }
    Ok(Policy::QTable(table))
}

/// The labels `labels` of the Q-table field `name` as finite numbers.
fn finite_labels(path: &Path, name: &str, labels: &[String]) -> Result<Vec<f64>> {
    labels
        .iter()
        .enumerate()
        .map(|(i, l)| match l.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(Error::format(
                path,
                format!("field `{name}[{i}]`: `{l}` is not a finite number"),
            )),
        })
        .collect()
}

/// Check that `policy` (as [`parse_policy`] returns it) fits the environment of `config`,
/// before any episode runs: a Q-table's state labels are `discrete.depth_bins_mm` and its
/// action labels the experiment's action set (`discrete.stiffness_actions`, or
/// `discrete.position_actions_mm`), value for value; an actor reads the 8-dimensional
/// observation, outputs K1, K2, K3, and its action bounds lie inside
/// `continuous.stiffness_range`.
///
/// # Errors
/// [`Error::Other`] naming the policy's field and the configuration's.
pub fn check_policy(policy: &Policy, config: &ExperimentConfig) -> Result<()> {
    match policy {
        Policy::QTable(table) => check_qtable(table, config),
        Policy::Actor(actor) => check_actor(actor, config),
    }
}

fn check_qtable(table: &QTable, config: &ExperimentConfig) -> Result<()> {
    let kind = config.run.experiment;
    if let Some(saved) = table.meta_value("experiment")
        && saved.parse::<ExperimentKind>().ok() != Some(kind)
    {
        return Err(Error::Other(format!(
            "a Q-table of the {saved} experiment cannot be evaluated as {kind}"
        )));
    }
    if !matches!(kind, ExperimentKind::Sarsa | ExperimentKind::Position) {
        return Err(Error::Other(format!(
            "a Q-table is the policy of position or sarsa, not of the {kind} experiment"
        )));
    }
    let same = |labels: &[String], values: &[f64]| {
        labels.len() == values.len()
            && labels.iter().zip(values).all(|(l, v)| l.parse::<f64>().ok() == Some(*v))
    };
    let bins = &config.discrete.depth_bins_mm;
    if !same(table.state_labels(), bins) {
        return Err(Error::Other(format!(
            "the Q-table's {} states (state_labels {:?}) are not the configuration's \
             discrete.depth_bins_mm {bins:?} ({} states): evaluate it with the \
             configuration it was trained with (its run folder's config.toml)",
            table.n_states(),
            table.state_labels(),
            bins.len()
        )));
    }
    let (values, field) = discrete_values(config);
    if !same(table.action_labels(), values) {
        return Err(Error::Other(format!(
            "the Q-table's {} actions (action_labels {:?}) are not the configuration's \
             {field} {values:?}: evaluate it with the configuration it was trained with \
             (its run folder's config.toml)",
            table.n_actions(),
            table.action_labels()
        )));
    }
    Ok(())
}

fn check_actor(actor: &Actor, config: &ExperimentConfig) -> Result<()> {
    if config.run.experiment != ExperimentKind::Ddpg {
        return Err(Error::Other(format!(
            "an actor is the policy of ddpg, not of the {} experiment",
            config.run.experiment
        )));
    }
    let env = continuous_env(config)?;
    let crate::env::Space::Box { low, .. } = env.observation_space() else {
        return Err(Error::Other("the ddpg observation is a box".into()));
    };
    let observations = low.len();
    let net = actor.network();
    if net.input_dim() != observations || net.output_dim() != 3 {
        return Err(Error::Other(format!(
            "the actor's network maps {} inputs to {} outputs, but the ddpg experiment's \
             observation has {observations} components and its action 3 (K1, K2, K3)",
            net.input_dim(),
            net.output_dim()
        )));
    }
    let [lo, hi] = config.continuous.stiffness_range;
    let inside = |v: &f64| lo <= *v && *v <= hi;
    if !actor.action_low().iter().chain(actor.action_high()).all(inside) {
        return Err(Error::Other(format!(
            "the actor's action bounds action_low {:?}, action_high {:?} leave the \
             configuration's continuous.stiffness_range [{lo}, {hi}]",
            actor.action_low(),
            actor.action_high()
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_depth_bin_training_never_visited_is_marked_in_the_schedule() {
        let labels = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let mut table =
            QTable::with_labels(labels(&["10", "20", "30"]), labels(&["0.5", "2"])).unwrap();
        table.set_meta("experiment", "sarsa").unwrap();
        table.set(0, 1, -0.5);
        table.set(0, 0, -1.0);
        table.set(2, 0, 0.3);
        let bins = Policy::QTable(table).greedy_schedule(35.0).unwrap();
        let got: Vec<_> =
            bins.iter().map(|b| (b.from_mm, b.to_mm, b.stiffness, b.learned)).collect();
        assert_eq!(
            got,
            [(0.0, 10.0, 2.0, true), (10.0, 20.0, 0.5, false), (20.0, 35.0, 0.5, true)],
            "the middle bin's 0.5 is a tie among untouched values, not a choice"
        );
    }
}
