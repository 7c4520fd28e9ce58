//! Experiments end to end, from their configuration ([`crate::config`]): where every file goes ([`layout`], whose
//! [`layout::scan`] finds the finished runs), one run or
//! evaluation and its folder ([`mod@run`], resolved from what a user asks in [`options`]),
//! saved policies ([`policy`]), the rows a run records and the one CSV reader and writer
//! ([`record`]), the figures drawn from them ([`plot`]), the manifest of a finished
//! folder ([`manifest`]) and the write-once rules ([`claim`]), the gravity-compensation
//! calibration ([`calibration`]), the side-view animation of one episode ([`animation`]),
//! the constant-stiffness sweep ([`sweep`]), the parallel
//! reproduction over seeds with its checker ([`reproduce`]) and the robustness
//! evaluations ([`robustness`]).

pub mod animation;
pub mod calibration;
pub mod claim;
pub mod layout;
pub mod manifest;
pub mod options;
pub mod plot;
pub mod policy;
pub mod record;
pub mod reproduce;
pub mod robustness;
pub mod run;
pub mod sweep;

// The names the fuzz targets and other users of the library reach from here.
pub use policy::{Policy, check_policy, load_policy, parse_policy, policy_path, policy_sha256};
pub use record::{
    EpisodeRecord, StepRecord, parse_episodes, parse_steps, read_episodes, read_steps,
};
pub use run::{RunResult, evaluate, run, write_evaluation, write_run};
