//! An overlay laid over the defaults and validated (`overlay::resolve_value`, what
//! `--config` does), on arbitrary text. What validates must round-trip: its `config.toml`
//! text resolves again to the same configuration (a run folder must be repeatable).
#![no_main]

use libfuzzer_sys::fuzz_target;
use pegrl::config::overlay::resolve_value;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(value) = toml::from_str::<toml::Value>(text) else { return };
    if let Ok(config) = resolve_value(None, value, "fuzz.toml") {
        let written = config.to_toml();
        let back = toml::from_str::<toml::Value>(&written).expect("config.toml is TOML");
        let again = resolve_value(Some(config.run.experiment), back, "config.toml")
            .unwrap_or_else(|e| panic!("a valid configuration's config.toml is refused: {e}"));
        assert_eq!(again, config, "config.toml does not round-trip");
    }
});
