//! `pegrl::store::parse_policy` on arbitrary text (seeded with actor files), then
//! `check_policy` of what parses against the default configurations it could run under.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pegrl::config::ExperimentConfig;
use pegrl::config::kind::ExperimentKind;
use pegrl::store::{check_policy, parse_policy};
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(policy) = parse_policy(text, Path::new("fuzz.policy")) {
        for kind in [ExperimentKind::Ddpg] {
            let _ = check_policy(&policy, &ExperimentConfig::defaults(kind));
        }
    }
});
