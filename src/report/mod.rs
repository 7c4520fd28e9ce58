//! What is made from finished run folders: statistics ([`stats`]), the aggregate figures
//! with Table 3 of a reproduction ([`aggregate`]), Table 3 ([`mod@table3`]), the `check`
//! guard ([`mod@check`]), the robustness table with its verdicts and figure
//! ([`robustness`]) and the budget curves' table and figure ([`budget`]). It reads run folders through [`crate::store::scan`] and
//! runs no training or evaluation itself.

pub mod aggregate;
pub mod budget;
pub mod check;
pub mod robustness;
pub mod stats;
pub mod table3;

pub use check::{CheckLine, Expectations, all_pass, check, unfinished_reproduction};
pub use table3::{Baseline, RunSummary, TABLE3_CSV_HEADER, Table3, collect, table3};
