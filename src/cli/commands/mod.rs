//! One file per command: each turns its arguments into the library's options, calls the
//! library, and prints what it returns.

pub(crate) mod animate;
pub(crate) mod budget;
pub(crate) mod calibrate;
pub(crate) mod check;
pub(crate) mod compare;
pub(crate) mod config;
pub(crate) mod eval;
pub(crate) mod merge;
pub(crate) mod reproduce;
pub(crate) mod robustness;
pub(crate) mod run;
pub(crate) mod scene;
pub(crate) mod sweep;
