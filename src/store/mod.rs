//! The run-folder store: what is on disk and whether to trust it, without running anything.
//! Every file and folder name ([`layout`]), the one walk over the finished run folders of a
//! reproduction ([`scan`]), the manifest of a finished folder and its trust verdict
//! ([`manifest`]), who may write into a folder ([`claim`]), the rows a run records with the
//! one CSV reader and writer ([`record`]), and saved policies ([`policy`]).
//! docs/run-folders.md and docs/file-formats.md describe what these modules read and write.

pub mod claim;
pub mod layout;
pub mod manifest;
pub mod policy;
pub mod record;
pub mod scan;

// The names the fuzz targets and other users of the library reach from here.
pub use policy::{Policy, check_policy, load_policy, parse_policy, policy_path, policy_sha256};
pub use record::{
    EpisodeRecord, StepRecord, parse_episodes, parse_steps, read_episodes, read_steps,
};
