//! The one error type of pegrl: every variant names what the user must fix.

use std::fmt;
use std::path::PathBuf;

/// Anything that stops a command. Display gives the message printed to the user.
#[derive(Debug)]
pub enum Error {
    /// A configuration value is missing, unknown or outside its allowed range.
    Config {
        /// The file the value came from (`<defaults>`, or `<options>` for a value a caller
        /// set).
        file: String,
        /// The dotted field name, e.g. `task.hole_diameter_mm`.
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// A file could not be read or written.
    Io {
        /// The file or folder concerned.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A saved policy or data file does not parse.
    Format {
        /// The file concerned.
        path: PathBuf,
        /// Where and what.
        message: String,
    },
    /// An argument of a library call is outside what it accepts. `argument` names it as
    /// the call's options do (`seeds`, `sweep_grid`): a program that fills the options from
    /// its command line can point at its own flag, and take the error for a mistake on it.
    Argument {
        /// The argument, as the options struct or parameter calls it.
        argument: &'static str,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// What a folder holds stops the command: files pegrl does not write there, a finished
    /// folder it may not replace, results of another configuration or machine.
    Refused {
        /// The folder and what it holds.
        message: String,
        /// What the caller can change, if anything.
        remedy: Option<Remedy>,
    },
    /// Anything else, with its context.
    Other(String),
}

/// What a caller can change so that a refused command goes through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Remedy {
    /// Write somewhere else.
    OtherFolder,
    /// Replace what pegrl wrote there (removing those files only), or write somewhere else.
    Replace,
}

impl Remedy {
    /// The remedy in the library's words.
    pub fn describe(self) -> &'static str {
        match self {
            Remedy::OtherFolder => "choose another output folder",
            Remedy::Replace => {
                "replace it (pegrl then removes the files it wrote there, and only those), or \
                 choose another output folder"
            }
        }
    }
}

impl Error {
    /// A configuration error for `field` of `file`; its numbers are written as a file
    /// holds them ([`readable_numbers`]).
    pub fn config(
        file: impl Into<String>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        let message = readable_numbers(&message.into());
        Error::Config { file: file.into(), field: field.into(), message }
    }

    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }

    /// A parse error in the data file `path` ([`readable_numbers`]).
    pub fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Format { path: path.into(), message: readable_numbers(&message.into()) }
    }

    /// An argument `argument` outside what the call accepts ([`readable_numbers`]).
    pub fn argument(argument: &'static str, message: impl Into<String>) -> Self {
        Error::Argument { argument, message: readable_numbers(&message.into()) }
    }

    /// A refusal by what a folder holds, with what would let the command go on.
    pub fn refused(message: impl Into<String>, remedy: Option<Remedy>) -> Self {
        Error::Refused { message: message.into(), remedy }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Config { file, field, message } => {
                write!(f, "{file}: field `{field}`: {message}")
            }
            Error::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Error::Format { path, message } => write!(f, "{}: {message}", path.display()),
            Error::Argument { argument, message } => write!(f, "{argument}: {message}"),
            Error::Refused { message, remedy: None } => write!(f, "{message}"),
            Error::Refused { message, remedy: Some(r) } => write!(f, "{message}: {}", r.describe()),
            Error::Other(message) => write!(f, "{message}"),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// `text` with every number that `f64`'s `Display` spelt out in more than twenty digits (a
/// magnitude from 1e21 up, or below 1e-20) written in its shortest exponent form, as a file
/// writes it: `got 1e308`, not the 309 digits `format!("{}", 1e308)` gives. Every range
/// error of a configuration, an argument or a data file goes through it, whoever formats
/// it. A number of twenty digits or fewer (every `u64`, so every seed and count) is left as
/// it is, and so is a run of digits that is no `f64`'s `Display` (an integer beyond `f64`'s
/// exact ones, a hash).
pub fn readable_numbers(text: &str) -> String {
    const DIGITS: usize = 20;
    let bytes = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < bytes.len() {
        let start = i;
        let after_digit = start > 0 && (bytes[start - 1].is_ascii_alphanumeric());
        let mut end = i + usize::from(bytes[i] == b'-');
        let digits_from = end;
        while end < bytes.len() && bytes[end].is_ascii_digit() {
            end += 1;
        }
        if end > digits_from && end + 1 < bytes.len() && bytes[end] == b'.' {
            let fraction = end + 1;
            let mut e = fraction;
            while e < bytes.len() && bytes[e].is_ascii_digit() {
                e += 1;
            }
            if e > fraction {
                end = e;
            }
        }
        let token = &text[start..end];
        let digits = token.bytes().filter(u8::is_ascii_digit).count();
        if end == digits_from || after_digit {
            // Not the start of a number: copy one character.
            let c = text[start..].chars().next().unwrap_or_default();
            out.push(c);
            i = start + c.len_utf8().max(1);
            continue;
        }
        match token.parse::<f64>() {
            Ok(v) if digits > DIGITS && v.is_finite() && format!("{v}") == token => {
                out.push_str(&format!("{v:e}"));
            }
            _ => out.push_str(token),
        }
        i = end;
    }
    out
}

/// `Ok` when `ok` holds, else the configuration error for `field` of `file`: the one check
/// every `validate` is written with.
pub fn require(file: &str, field: &str, ok: bool, message: impl Into<String>) -> Result<()> {
    if ok { Ok(()) } else { Err(Error::config(file, field, message)) }
}

/// `Ok` when `v` is a finite number in the closed range `[lo, hi]`, else the configuration
/// error for `field` of `file`: "must be in [lo, hi], got v".
pub fn require_within(file: &str, field: &str, v: f64, lo: f64, hi: f64) -> Result<()> {
    let ok = v.is_finite() && lo <= v && v <= hi;
    require(file, field, ok, format!("must be in [{lo}, {hi}], got {v}"))
}

/// `Ok` when `v` is a finite number in `(lo, hi]`, `lo` itself refused, else the
/// configuration error for `field` of `file`: "must be in (lo, hi], got v".
pub fn require_above(file: &str, field: &str, v: f64, lo: f64, hi: f64) -> Result<()> {
    let ok = v.is_finite() && lo < v && v <= hi;
    require(file, field, ok, format!("must be in ({lo}, {hi}], got {v}"))
}

/// `Ok` when `v` is a finite number greater than 0, else the configuration error for
/// `field` of `file`: "must be in (0, ∞), got v".
pub fn require_positive(file: &str, field: &str, v: f64) -> Result<()> {
    require(file, field, v.is_finite() && v > 0.0, format!("must be in (0, ∞), got {v}"))
}

/// `Ok` when the integer `n` is in the closed range `[lo, hi]`, else the configuration
/// error for `field` of `file`: "must be in [lo, hi], got n".
pub fn require_count(file: &str, field: &str, n: usize, lo: usize, hi: usize) -> Result<()> {
    require(file, field, (lo..=hi).contains(&n), format!("must be in [{lo}, {hi}], got {n}"))
}

/// Result with pegrl's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Deserializers of the configuration's fixed-length number arrays (`tilt_deg = [5, 10]`,
/// `payload_com_mm = [x, y, z]`), whose error says what was given and the form the field
/// takes, where serde's own says only "invalid length 3, expected fewer elements in array".
/// Shared, as this module is, since the fields live in every layer (sim, fuzzy, env,
/// experiment).
pub(crate) mod arrays {
    use serde::Deserializer;
    use serde::de::{Error as _, SeqAccess, Visitor};
    use std::fmt;

    /// Visits an array of exactly `N` numbers of the form `form` (`[min, max]`).
    struct Numbers<const N: usize>(&'static str);

    impl<'de, const N: usize> Visitor<'de> for Numbers<N> {
        type Value = [f64; N];

        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "{}, an array of {N} numbers", self.0)
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[f64; N], A::Error> {
            let mut given = Vec::new();
            while let Some(v) = seq.next_element::<f64>()? {
                given.push(v);
            }
            <[f64; N]>::try_from(given.as_slice()).map_err(|_| {
                let shown: Vec<String> = given.iter().map(f64::to_string).collect();
                let s = if given.len() == 1 { "" } else { "s" };
                A::Error::custom(format!(
                    "given [{}] ({} number{s}); expected {}, an array of {N} numbers",
                    shown.join(", "),
                    given.len(),
                    self.0
                ))
            })
        }
    }

    /// A range `[min, max]`.
    pub(crate) fn range<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
        d.deserialize_seq(Numbers::<2>("[min, max]"))
    }

    /// A vector `[x, y, z]`.
    pub(crate) fn xyz<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
        d.deserialize_seq(Numbers::<3>("[x, y, z]"))
    }

    /// The constant baseline's stiffness `[K1, K2, K3]`.
    pub(crate) fn stiffness<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
        d.deserialize_seq(Numbers::<3>("[K1, K2, K3]"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The message of the configuration error `r`, which must be one for `f.toml`/`x.y`.
    fn message(r: Result<()>) -> String {
        match r {
            Err(Error::Config { file, field, message }) => {
                assert_eq!((file.as_str(), field.as_str()), ("f.toml", "x.y"));
                message
            }
            other => panic!("expected a config error, got {other:?}"),
        }
    }

    #[test]
    fn range_checks_keep_their_bounds_and_name_range_and_value() {
        let (f, x) = ("f.toml", "x.y");
        assert!(require_within(f, x, 0.0, 0.0, 1.0).is_ok());
        assert!(require_within(f, x, 1.0, 0.0, 1.0).is_ok());
        assert_eq!(message(require_within(f, x, 1.5, 0.0, 1.0)), "must be in [0, 1], got 1.5");
        assert!(require_within(f, x, f64::NAN, 0.0, 1.0).is_err());
        assert!(require_above(f, x, 1.0, 0.0, 1.0).is_ok());
        assert_eq!(message(require_above(f, x, 0.0, 0.0, 1.0)), "must be in (0, 1], got 0");
        assert!(require_above(f, x, f64::NAN, 0.0, 1.0).is_err());
        assert!(require_positive(f, x, 1e-300).is_ok());
        assert_eq!(message(require_positive(f, x, 0.0)), "must be in (0, ∞), got 0");
        assert!(require_positive(f, x, f64::INFINITY).is_err());
        assert!(require_count(f, x, 1, 1, 3).is_ok() && require_count(f, x, 3, 1, 3).is_ok());
        assert_eq!(message(require_count(f, x, 0, 1, 3)), "must be in [1, 3], got 0");
        let huge = message(require_within(f, x, -1e308, 0.0, 1e300));
        assert_eq!(huge, "must be in [0, 1e300], got -1e308");
        assert_eq!(message(require_positive(f, x, -5e-300)), "must be in (0, ∞), got -5e-300");
    }

    #[test]
    fn only_numbers_of_more_than_twenty_digits_are_written_with_an_exponent() {
        let long = format!("got {}, {}, {} and {}", 1e308, -2.5e21, 1.5e-21, 1e19);
        assert_eq!(readable_numbers(&long), "got 1e308, -2.5e21, 1.5e-21 and 10000000000000000000");
        for kept in [
            "seed 9223372036854775807 of [0, 18446744073709551615]",
            "99999999999999999999999 (no f64 prints so)",
            "sha256 abc123456789012345678901234 and x-1.5",
            "µ 0.5 → 1e308 ü",
        ] {
            assert_eq!(readable_numbers(kept), kept);
        }
    }
}
