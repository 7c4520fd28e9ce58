//! Mamdani fuzzy inference ([`mamdani`]) and the fuzzy stiffness controller built on it
//! ([`controller`], paper §3.3; docs/model.md §4). The environment's fuzzy reward
//! (`env::reward`, a layer above) uses the same engine. Rule bases and membership functions
//! are configuration. This layer imports only the shared `error` module.

pub mod controller;
pub mod mamdani;
