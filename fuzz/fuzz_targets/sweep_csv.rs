//! `pegrl::experiment::sweep::parse_csv` (the reader of a sweep's `sweep.csv`) on arbitrary
//! bytes; what it accepts is then drawn as the heat map's model and its best constants
//! chosen, as every reader of a sweep does next.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pegrl::experiment::sweep;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    if let Ok(rows) = sweep::parse_csv(data, Path::new("sweep.csv")) {
        let _ = sweep::heat_map(&rows);
        let _ = (sweep::best(&rows), sweep::best_uniform(&rows));
    }
});
