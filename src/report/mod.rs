//! What is made from finished run folders: statistics ([`stats`]), figures ([`plot`]),
//! Table 3 ([`mod@table3`]) and the `check` guard ([`mod@check`]).

pub mod check;
pub mod plot;
pub mod robustness;
pub mod stats;
pub mod table3;

pub use check::*;
pub use table3::*;
