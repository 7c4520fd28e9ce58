//! The simulator: the peg and the hole ([`geometry`]), penalty contact with Coulomb friction
//! ([`contact`]), the F/T sensor and its gravity compensation ([`sensor`], [`calibrate`]),
//! the admittance law that turns a measured wrench into a commanded motion ([`admittance`]),
//! and the robot that follows the command with its rate, lag and limits ([`servo`])
//! (docs/model.md §1–3). The bottom layer: it imports nothing else of the crate but the
//! shared `error`, `io` and `seeding`, and knows nothing of episodes, rewards or agents.

pub mod admittance;
pub mod calibrate;
pub mod contact;
pub mod geometry;
pub mod local_contact;
pub mod sensor;
pub mod servo;
pub mod wrench;
