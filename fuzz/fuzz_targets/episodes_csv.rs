//! `pegrl::store::parse_episodes` (the reader of a run's `episodes.csv`) on arbitrary bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let _ = pegrl::store::parse_episodes(data, Path::new("episodes.csv"));
});
