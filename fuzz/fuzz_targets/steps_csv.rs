//! `pegrl::store::parse_steps` (the reader of a run's `steps.csv`) on arbitrary bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let _ = pegrl::store::parse_steps(data, Path::new("steps.csv"));
});
