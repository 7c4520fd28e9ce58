//! Experiments end to end: the resolved configuration, one run and its run folder
//! ([`mod@run`]), the overlay file ([`config_file`]), the manifest of a finished folder and the write-once
//! rules ([`manifest`]), the rows a run records ([`record`]) and the
//! parallel reproduction of every experiment over seeds ([`reproduce`]).

pub mod config_file;
pub mod manifest;
pub mod record;
pub mod reproduce;
pub mod robustness;
pub mod run;
pub mod sweep;

pub use run::*;
