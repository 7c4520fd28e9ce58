//! The commands' workflows, each a few calls of the layers below in the one order that
//! makes it: a whole reproduction (its runs, then the figures and Table 3, then the
//! robustness table), the merge of a sharded one, the robustness table of a reproduction
//! folder, Table 3 of a checked folder, a regression check, and the budget curves. The command line only
//! turns its arguments into the options these take and prints what they return.

pub mod budget;
pub mod check;
pub mod reproduce;

pub use check::{CheckOutcome, check};
pub use reproduce::{
    ReproduceOutcome, RobustnessOutcome, Stages, compare, merge, reproduce, robustness,
};
