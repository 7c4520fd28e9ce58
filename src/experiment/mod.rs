//! Experiments end to end: the resolved configuration, one run and its run folder
//! ([`mod@run`]), the overlay file ([`config_file`]), the rows a run records ([`record`]) and the
//! parallel reproduction of every experiment over seeds ([`reproduce`]).

pub mod config_file;
pub mod record;
pub mod reproduce;
pub mod robustness;
pub mod run;
pub mod sweep;

pub use run::*;
