//! # pegrl
//!
//! A simulator and experiment runner for robotic peg-in-hole insertion under variable
//! admittance control, reproducing Li, Yuan & Niu, *Robotic Peg-in-Hole Assembly Strategy
//! Research Based on Reinforcement Learning Algorithm* (Applied Sciences 2022).
//!
//! Units inside the library are N, mm, s and rad; degrees appear only at the edges
//! (configuration files, command line, figures).

#![warn(missing_docs)]

pub mod admittance;
pub mod calibrate;
pub mod config_file;
pub mod contact;
pub mod ddpg;
pub mod env;
pub mod error;
pub mod experiment;
pub mod fuzzy;
pub mod fuzzy_control;
pub mod geometry;
pub mod io;
pub mod nn;
pub mod noise;
pub mod peg_env;
pub mod plot;
pub mod record;
pub mod replay;
pub mod report;
pub mod reproduce;
pub mod reward;
pub mod runner;
pub mod sarsa;
pub mod seeding;
pub mod sensor;
pub mod stats;
pub mod tasks;
pub mod wrench;
