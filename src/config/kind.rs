//! The experiments: the paper's four and the constant-admittance baseline, with the names
//! that folders, files and the command line use for them.

use crate::error::{Error, Result};
use clap::ValueEnum;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The experiments of the paper, plus the constant-admittance baseline.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, ValueEnum,
)]
#[serde(rename_all = "lowercase")]
#[value(rename_all = "lowercase")]
pub enum ExperimentKind {
    /// Constant admittance (Table 1 stiffness on every axis), no learning.
    Constant,
    /// SARSA(λ) moving x directly, other axes constant admittance (paper §3.2).
    Position,
    /// Mamdani fuzzy stiffness controller (paper §3.3).
    Fuzzy,
    /// SARSA(λ) variable stiffness (paper §3.4).
    Sarsa,
    /// DDPG variable stiffness (paper §3.5).
    Ddpg,
}

impl ExperimentKind {
    /// Every experiment, in the paper's order, the baseline first.
    pub const ALL: [ExperimentKind; 5] = [
        ExperimentKind::Constant,
        ExperimentKind::Position,
        ExperimentKind::Fuzzy,
        ExperimentKind::Sarsa,
        ExperimentKind::Ddpg,
    ];

    /// The name used on the command line and in folders.
    pub fn name(self) -> &'static str {
        match self {
            ExperimentKind::Constant => "constant",
            ExperimentKind::Position => "position",
            ExperimentKind::Fuzzy => "fuzzy",
            ExperimentKind::Sarsa => "sarsa",
            ExperimentKind::Ddpg => "ddpg",
        }
    }

    /// The paper's figure for this experiment.
    pub fn figure_title(self) -> &'static str {
        match self {
            ExperimentKind::Constant => "Constant admittance (Table 1 stiffness)",
            ExperimentKind::Position => "Fig. 7: assembly using position control",
            ExperimentKind::Fuzzy => "Fig. 8: compliance assembly using fuzzy control",
            ExperimentKind::Sarsa => "Fig. 9: variable stiffness using SARSA",
            ExperimentKind::Ddpg => "Fig. 12: variable stiffness using DDPG",
        }
    }

    /// Episodes of the paper's figure (the default of `--episodes`).
    pub fn default_episodes(self) -> usize {
        match self {
            ExperimentKind::Ddpg => 50,
            _ => 30,
        }
    }

    /// Whether the experiment learns (and so saves a policy).
    pub fn learns(self) -> bool {
        matches!(self, ExperimentKind::Position | ExperimentKind::Sarsa | ExperimentKind::Ddpg)
    }

    /// Position of the experiment in [`ExperimentKind::ALL`]: what numbers its bootstrap
    /// streams, so that adding a cell or a figure never shifts another's.
    pub fn index(self) -> u64 {
        ExperimentKind::ALL.iter().position(|&k| k == self).unwrap_or(0) as u64
    }
}

impl fmt::Display for ExperimentKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ExperimentKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        ExperimentKind::ALL.into_iter().find(|k| k.name() == s).ok_or_else(|| {
            Error::Other(format!(
                "unknown experiment `{s}`: expected one of constant, position, fuzzy, sarsa, ddpg"
            ))
        })
    }
}
