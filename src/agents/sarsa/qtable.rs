//! The state–action values of SARSA(λ), which are also its saved policy (`policy.qtable`).
//!
//! # The file
//!
//! A JSON object, in the envelope every policy file shares (`agents/file.rs`):
//!
//! ```json
//! {
//!   "format": "pegrl-qtable",
//!   "version": 2,
//!   "meta": { "experiment": "sarsa", "seed": "7" },
//!   "state_labels": ["5", "10", "15", "22", "26", "28", "30"],
//!   "action_labels": ["0.1", "1", "1.5", "2", "4"],
//!   "q": [[-0.5, -1.25, 0.0, -3.0000000000000004, -2.0], …]
//! }
//! ```
//!
//! - `meta`: free string key/value pairs that make the file self-describing (experiment,
//!   seed, episodes …); the learner does not use them. Keys are one word, values one line.
//! - `state_labels`, `action_labels`: at least one each (for example the depth bins in mm
//!   and the stiffness values), each non-empty and free of whitespace.
//! - `q`: one row per state label, each with one finite value per action label, written
//!   in the shortest form that parses back to the same `f64`, so saving and loading
//!   reproduces every bit.
//!
//! Version 1 was a line-oriented text format starting `# pegrl Q-table v1`; such a file is
//! refused with a message saying so. Any other deviation is an [`Error::Format`] that names
//! the file and the field.

use crate::agents::file;
use crate::env::Space;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The `"format"` of a Q-table file.
pub const QTABLE_FORMAT: &str = "pegrl-qtable";
/// The `"version"` of the Q-table file this build writes and reads (1 was a text format).
pub const QTABLE_VERSION: u32 = 2;

/// A Q-table file: the envelope, then the table.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct QTableFile {
    format: String,
    version: u32,
    #[serde(deserialize_with = "unique_keys")]
    meta: BTreeMap<String, String>,
    state_labels: Vec<String>,
    action_labels: Vec<String>,
    /// One row per state, one value per action.
    q: Vec<Vec<f64>>,
}

/// State–action values Q(s, a) for `n_states × n_actions` pairs, with labels for the
/// states and actions and free key/value metadata, so that a saved policy says what it is.
#[derive(Debug, Clone, PartialEq)]
pub struct QTable {
    n_states: usize,
    // The learner updates every value per step in one loop over `values` and its traces.
    pub(super) n_actions: usize,
    /// Row-major: `values[s * n_actions + a]`.
    pub(super) values: Vec<f64>,
    state_labels: Vec<String>,
    action_labels: Vec<String>,
    meta: BTreeMap<String, String>,
}

/// A JSON object into a map, refusing a key that appears twice (a `BTreeMap` alone would keep
/// the last silently, and the file would not say what the table was saved with).
fn unique_keys<'de, D: serde::Deserializer<'de>>(
    deserializer: D,
) -> std::result::Result<BTreeMap<String, String>, D::Error> {
    struct Unique;
    impl<'de> serde::de::Visitor<'de> for Unique {
        type Value = BTreeMap<String, String>;
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("an object of string values")
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(
            self,
            mut access: A,
        ) -> std::result::Result<Self::Value, A::Error> {
            let mut map = BTreeMap::new();
            while let Some((key, value)) = access.next_entry::<String, String>()? {
                if map.contains_key(&key) {
                    return Err(serde::de::Error::custom(format_args!(
                        "field `meta`: key `{key}` appears twice"
                    )));
                }
                map.insert(key, value);
            }
            Ok(map)
        }
    }
    deserializer.deserialize_map(Unique)
}

/// A label or metadata key is one word of the file format.
fn check_word(kind: &str, word: &str) -> Result<()> {
    if word.is_empty() || word.chars().any(char::is_whitespace) {
        Err(Error::Other(format!(
            "Q-table {kind} `{word}` must be non-empty and free of whitespace"
        )))
    } else {
        Ok(())
    }
}

impl QTable {
    /// An all-zero table whose labels are the indices `0 … n − 1`.
    pub fn new(n_states: usize, n_actions: usize) -> Result<Self> {
        Self::with_labels(
            (0..n_states).map(|i| i.to_string()).collect(),
            (0..n_actions).map(|i| i.to_string()).collect(),
        )
    }

    /// An all-zero table with one state per state label and one action per action label,
    /// e.g. the depth bins `["5", "10", …]` and the stiffness values `["0.1", "1", …]`.
    pub fn with_labels(state_labels: Vec<String>, action_labels: Vec<String>) -> Result<Self> {
        if state_labels.is_empty() || action_labels.is_empty() {
            return Err(Error::Other(format!(
                "a Q-table needs at least one state and one action, got {} × {}",
                state_labels.len(),
                action_labels.len()
            )));
        }
        for label in &state_labels {
            check_word("state label", label)?;
        }
        for label in &action_labels {
            check_word("action label", label)?;
        }
        let (n_states, n_actions) = (state_labels.len(), action_labels.len());
        Ok(QTable {
            n_states,
            n_actions,
            values: vec![0.0; n_states * n_actions],
            state_labels,
            action_labels,
            meta: BTreeMap::new(),
        })
    }

    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// Number of actions.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// Q(s, a).
    ///
    /// # Panics
    /// If `state` or `action` is out of range (a programming error, not user input).
    pub fn get(&self, state: usize, action: usize) -> f64 {
        self.values[self.index(state, action)]
    }

    /// Set Q(s, a).
    ///
    /// # Panics
    /// If `state` or `action` is out of range.
    pub fn set(&mut self, state: usize, action: usize, value: f64) {
        let i = self.index(state, action);
        self.values[i] = value;
    }

    /// The values of every action in `state`.
    ///
    /// # Panics
    /// If `state` is out of range.
    pub fn row(&self, state: usize) -> &[f64] {
        assert!(state < self.n_states, "state {state} outside 0..{}", self.n_states);
        &self.values[state * self.n_actions..(state + 1) * self.n_actions]
    }

    /// All values, row-major (`state * n_actions + action`).
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The state labels, one per state.
    pub fn state_labels(&self) -> &[String] {
        &self.state_labels
    }

    /// The action labels, one per action.
    pub fn action_labels(&self) -> &[String] {
        &self.action_labels
    }

    /// The metadata, sorted by key.
    pub fn meta(&self) -> &BTreeMap<String, String> {
        &self.meta
    }

    /// The metadata value of `key`, if any.
    pub fn meta_value(&self, key: &str) -> Option<&str> {
        self.meta.get(key).map(String::as_str)
    }

    /// Set (or replace) a metadata entry. The key is one word; the value is one line
    /// without tabs and without leading or trailing whitespace (so it survives the file).
    pub fn set_meta(&mut self, key: impl Into<String>, value: impl Into<String>) -> Result<()> {
        let (key, value) = (key.into(), value.into());
        check_word("metadata key", &key)?;
        if value.trim() != value || value.chars().any(char::is_control) {
            return Err(Error::Other(format!(
                "Q-table metadata value `{value}` of `{key}` must be one line without control \
                 characters or leading/trailing whitespace"
            )));
        }
        self.meta.insert(key, value);
        Ok(())
    }

    /// The action of highest value in `state`; ties go to the lowest index, so the greedy
    /// policy is deterministic.
    ///
    /// # Panics
    /// If `state` is out of range.
    pub fn greedy(&self, state: usize) -> usize {
        let row = self.row(state);
        let mut best = 0;
        for (a, &q) in row.iter().enumerate().skip(1) {
            if q > row[best] {
                best = a;
            }
        }
        best
    }

    /// Check that this table fits an environment's observation and action spaces, both of
    /// which must be discrete with the table's sizes (a saved policy for 7 depth bins cannot
    /// drive an environment with 6).
    pub fn check_spaces(&self, observation: &Space, action: &Space) -> Result<()> {
        let fits = |space: &Space, n: usize| matches!(space, Space::Discrete(m) if *m == n);
        if fits(observation, self.n_states) && fits(action, self.n_actions) {
            Ok(())
        } else {
            Err(Error::Other(format!(
                "the Q-table has {} states × {} actions, but the environment's spaces are \
                 {observation:?} (observations) and {action:?} (actions)",
                self.n_states, self.n_actions
            )))
        }
    }

    /// The table as the JSON file of the module documentation.
    pub fn to_text(&self) -> String {
        file::to_text(&QTableFile {
            format: QTABLE_FORMAT.to_string(),
            version: QTABLE_VERSION,
            meta: self.meta.clone(),
            state_labels: self.state_labels.clone(),
            action_labels: self.action_labels.clone(),
            q: self.values.chunks_exact(self.n_actions).map(<[f64]>::to_vec).collect(),
        })
    }

    /// Save atomically to `path`. A table holding NaN or ±∞ (a diverged learner) is
    /// refused rather than written as a file that would not load.
    pub fn save(&self, path: &Path) -> Result<()> {
        if let Some(i) = self.values.iter().position(|q| !q.is_finite()) {
            return Err(Error::Other(format!(
                "{}: not saved: Q(state {}, action {}) = {} is not finite",
                path.display(),
                i / self.n_actions,
                i % self.n_actions,
                self.values[i]
            )));
        }
        crate::io::write_atomic(path, self.to_text().as_bytes())
    }

    /// Load a table saved by [`QTable::save`].
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse(&text, path)
    }

    /// Parse the JSON file format; `path` only names the file in errors.
    ///
    /// # Errors
    /// [`Error::Format`] naming the file and the field: another format or version, a
    /// missing or unknown field, labels that [`QTable::with_labels`] refuses, a row of the
    /// wrong length, or metadata that [`QTable::set_meta`] refuses.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let f: QTableFile = file::parse(text, path, QTABLE_FORMAT, QTABLE_VERSION)?;
        let field = |name: &str, e: Error| Error::format(path, format!("field `{name}`: {e}"));
        for (name, labels) in
            [("state_labels", &f.state_labels), ("action_labels", &f.action_labels)]
        {
            if labels.is_empty() {
                return Err(field(name, Error::Other("a Q-table needs at least one".into())));
            }
            for (i, label) in labels.iter().enumerate() {
                check_word("label", label).map_err(|e| field(&format!("{name}[{i}]"), e))?;
            }
        }
        // The rows are checked before the table is allocated, so that the labels alone
        // (a million of each, say) do not decide how much memory is asked for.
        let (n_states, n_actions) = (f.state_labels.len(), f.action_labels.len());
        if f.q.len() != n_states {
            return Err(field(
                "q",
                Error::Other(format!(
                    "{} rows for {n_states} state labels (one row per state)",
                    f.q.len()
                )),
            ));
        }
        for (s, row) in f.q.iter().enumerate() {
            if row.len() != n_actions {
                return Err(field(
                    &format!("q[{s}]"),
                    Error::Other(format!(
                        "{} values for {n_actions} action labels (one value per action)",
                        row.len()
                    )),
                ));
            }
        }
        let mut table = QTable::with_labels(f.state_labels, f.action_labels)?;
        table.values = f.q.concat();
        for (key, value) in f.meta {
            table.set_meta(&key, value).map_err(|e| field(&format!("meta.{key}"), e))?;
        }
        Ok(table)
    }

    pub(super) fn index(&self, state: usize, action: usize) -> usize {
        assert!(
            state < self.n_states && action < self.n_actions,
            "pair (state {state}, action {action}) outside the {} × {} Q-table",
            self.n_states,
            self.n_actions
        );
        state * self.n_actions + action
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_rejects_bad_shapes_labels_and_metadata() {
        assert!(QTable::new(0, 3).is_err());
        assert!(QTable::new(3, 0).is_err());
        assert!(QTable::with_labels(vec!["5 mm".into()], vec!["1".into()]).is_err());
        assert!(QTable::with_labels(vec!["".into()], vec!["1".into()]).is_err());
        let mut t = QTable::new(2, 2).unwrap();
        assert!(t.set_meta("two words", "x").is_err());
        assert!(t.set_meta("k", " padded").is_err());
        assert!(t.set_meta("k", "a\nb").is_err());
        t.set_meta("note", "several words are fine").unwrap();
        assert_eq!(t.meta_value("note"), Some("several words are fine"));
        assert!(t.check_spaces(&Space::Discrete(2), &Space::Discrete(2)).is_ok());
        assert!(t.check_spaces(&Space::Discrete(3), &Space::Discrete(2)).is_err());
        let continuous = Space::Box { low: vec![0.0; 2], high: vec![1.0; 2] };
        assert!(t.check_spaces(&Space::Discrete(2), &continuous).is_err());
    }

    #[test]
    fn file_format_is_the_documented_one() {
        let mut t =
            QTable::with_labels(vec!["5".into(), "10".into()], vec!["0.1".into(), "4".into()])
                .unwrap();
        t.set_meta("experiment", "sarsa").unwrap();
        t.set(0, 1, -0.1);
        t.set(1, 0, 1.0 / 3.0);
        let want = r#"{
  "format": "pegrl-qtable",
  "version": 2,
  "meta": {
    "experiment": "sarsa"
  },
  "state_labels": ["5", "10"],
  "action_labels": ["0.1", "4"],
  "q": [
    [0.0, -0.1],
    [0.3333333333333333, 0.0]
  ]
}
"#;
        assert_eq!(t.to_text(), want);
        assert_eq!(QTable::parse(want, Path::new("t")).unwrap(), t);
    }

    #[test]
    fn bad_files_name_the_file_and_the_field() {
        let good = QTable::with_labels(vec!["5".into(), "10".into()], vec!["a".into(), "b".into()])
            .unwrap()
            .to_text();
        let err = |text: &str| QTable::parse(text, Path::new("p.qtable")).unwrap_err().to_string();
        for (from, to, want) in [
            ("\"version\": 2", "\"version\": 1", "field `version`: pegrl-qtable version 1"),
            (
                "\"pegrl-qtable\"",
                "\"pegrl-mlp\"",
                "field `format`: \"pegrl-mlp\" is not pegrl-qtable",
            ),
            ("\"10\"", "\"10 mm\"", "field `state_labels[1]`: Q-table label `10 mm` must be"),
            ("[0.0, 0.0]\n  ]", "[0.0]\n  ]", "field `q[1]`: 1 values for 2"),
            ("\"meta\": {}", "\"meta\": {\"two words\": \"x\"}", "field `meta.two words`"),
            ("\"q\"", "\"qq\"", "unknown field `qq`"),
            ("0.0", "1e999", "number out of range"),
        ] {
            assert!(good.contains(from), "{from:?} not in {good}");
            let message = err(&good.replacen(from, to, 1));
            assert!(message.starts_with("p.qtable: ") && message.contains(want), "{to}: {message}");
        }
        let no_row = good.replacen(",\n    [0.0, 0.0]", "", 1);
        assert!(err(&no_row).contains("field `q`: 1 rows for 2 state labels"), "{}", err(&no_row));
        assert!(err("").contains("p.qtable: the file is empty, not a pegrl-qtable file"));
        assert!(
            err("# pegrl Q-table v1\nstates 2\n").contains("old `# pegrl Q-table` text format")
        );
    }
}
