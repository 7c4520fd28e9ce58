//! # pegrl
//!
//! A simulator and experiment runner for robotic peg-in-hole insertion under variable
//! admittance control, reproducing Li, Yuan & Niu, *Robotic Peg-in-Hole Assembly Strategy
//! Research Based on Reinforcement Learning Algorithm* (Applied Sciences 2022).
//!
//! Units inside the library are N, mm, s and rad; degrees appear only at the edges
//! (configuration files, command line, figures).

#![warn(missing_docs)]
// The matrix products run in matrixmultiply through nalgebra's safe API; nothing here needs more.
#![forbid(unsafe_code)]

pub mod agents;
pub mod config;
pub mod draw;
pub mod env;
pub mod error;
pub mod experiment;
pub mod fuzzy;
pub mod io;
pub mod report;
pub mod seeding;
pub mod sim;
pub mod store;
pub mod workflow;
