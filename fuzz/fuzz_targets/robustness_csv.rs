//! `RobustnessRow::parse` (the reader of a reproduction's
//! `robustness.csv`) on arbitrary bytes; what it accepts is then judged and written as
//! `robustness.md` is.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pegrl::report::robustness::{self, RobustnessRow};
use pegrl::store::record::Table;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    if let Ok(rows) = RobustnessRow::parse(data, Path::new("robustness.csv")) {
        let _ = robustness::claims(&rows);
        let _ = robustness::markdown(&rows, None, &[]);
    }
});
