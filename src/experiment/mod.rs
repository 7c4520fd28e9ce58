//! The jobs: experiments run end to end, from their configuration ([`crate::config`]) into
//! the run-folder store ([`crate::store`]). One run or evaluation and its folder
//! ([`mod@run`], resolved from what a user asks in [`options`]), the figures drawn from the
//! records ([`plot`]), the gravity-compensation calibration ([`calibration`]), the side-view
//! animation of one episode ([`animation`]), the constant-stiffness sweep ([`sweep`]), the
//! parallel reproduction over seeds with its checker ([`reproduce`]), the shards both of
//! them split into ([`shard`]) and the robustness
//! evaluations ([`robustness`]).

pub mod animation;
pub mod calibration;
pub mod options;
pub mod plot;
pub mod reproduce;
pub mod robustness;
pub mod run;
pub mod shard;
pub mod sweep;

// The names the fuzz targets and other users of the library reach from here.
pub use run::{RunResult, evaluate, run, write_evaluation, write_run};
