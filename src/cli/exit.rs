//! A failure as the user sees it: its message, in the command line's words, and the exit
//! status. The library's errors say what went wrong in its own terms; only here do they
//! become flags and codes: 2 for a mistake on the command line (a flag's value the library
//! refuses, or a configuration the flags made invalid, as clap's own errors exit 2), 1 for
//! everything else.

use crate::cli::output::{STDOUT, results};
use pegrl::error::{Error, Remedy};
use pegrl::experiment::options::SETTINGS;
use std::path::Path;
use std::process::ExitCode;

/// What the command line calls the values of its flags in a configuration error.
const COMMAND_LINE: &str = "<command line>";

/// The flag that sets each configuration field a flag sets (`pegrl eval --tilt-deg`, …): a
/// configuration the flags made invalid is told by the flag's name, beside the field's.
const FIELD_FLAGS: [(&str, &str); 5] = [
    ("task.tilt_deg", "--tilt-deg"),
    ("task.offset_mm", "--offset-mm"),
    ("run.episodes", "--episodes"),
    ("run.seed", "--seed"),
    ("constant.stiffness", "--stiffness"),
];

/// The library's arguments that the command line takes as a positional value, by the name
/// its usage line gives them.
const POSITIONAL: [(&str, &str); 1] = [("source", "EXPERIMENT|POLICY")];

/// The flag of the library's argument `argument` (`sweep_grid` → `--sweep-grid`), or the
/// name of the positional value that sets it.
fn flag(argument: &str) -> String {
    match POSITIONAL.iter().find(|(name, _)| *name == argument) {
        Some((_, value)) => format!("<{value}>"),
        None => format!("--{}", argument.replace('_', "-")),
    }
}

/// What to do about a refusal, in flags.
fn remedy(remedy: Remedy) -> &'static str {
    match remedy {
        Remedy::OtherFolder => "choose another --out",
        Remedy::Replace => {
            "pass --force to replace it (pegrl then removes the files it wrote there, and only \
             those), or choose another --out"
        }
    }
}

/// The message printed for `e`.
pub(crate) fn message(e: &Error) -> String {
    match e {
        Error::Argument { argument, message } => format!("{}: {message}", flag(argument)),
        Error::Refused { message, remedy: Some(r) } => format!("{message}: {}", remedy(*r)),
        Error::Io { path, source } if path == Path::new(STDOUT) => match results() {
            Some(results) => format!(
                "{STDOUT}: {source}; the results in {} are finished and whole (a rerun finds \
                 them finished): only what the command prints was lost",
                results.display()
            ),
            None => e.to_string(),
        },
        Error::Config { file, field, message } if file == SETTINGS => {
            let by =
                FIELD_FLAGS.iter().find(|(f, _)| f == field).map_or(COMMAND_LINE, |(_, flag)| flag);
            format!("{by}: field `{field}`: {message}")
        }
        other => other.to_string(),
    }
}

/// The exit status of a command that failed with `e`.
pub(crate) fn code(e: &Error) -> ExitCode {
    match e {
        Error::Argument { .. } => ExitCode::from(2),
        Error::Config { file, .. } if file == SETTINGS => ExitCode::from(2),
        _ => ExitCode::from(1),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arguments_name_their_flag_and_exit_two_and_refusals_say_the_flag_to_pass() {
        let e = Error::argument("sweep_grid", "the grid is empty");
        assert_eq!(message(&e), "--sweep-grid: the grid is empty");
        let e = Error::argument("source", "no such file");
        assert_eq!(message(&e), "<EXPERIMENT|POLICY>: no such file");
        assert_eq!(code(&e), ExitCode::from(2));
        let e = Error::refused("r holds a finished training run", Some(Remedy::Replace));
        assert!(message(&e).contains("pass --force") && message(&e).contains("--out"));
        assert_eq!(code(&e), ExitCode::from(1));
        assert!(e.to_string().contains("replace it") && !e.to_string().contains("--"));
        let e = Error::config(SETTINGS, "task.tilt_deg", "must be increasing");
        assert_eq!(message(&e), "--tilt-deg: field `task.tilt_deg`: must be increasing");
        let e = Error::config(SETTINGS, "task.success_depth_mm", "must be below the depth");
        assert_eq!(
            message(&e),
            "<command line>: field `task.success_depth_mm`: must be below the depth"
        );
        assert_eq!(code(&e), ExitCode::from(2));
        let e = Error::config("o.toml", "task.tilt_deg", "must be increasing");
        assert_eq!(code(&e), ExitCode::from(1));
        let e = Error::Other("x".into());
        assert_eq!((message(&e), code(&e)), ("x".to_string(), ExitCode::from(1)));
    }
}
