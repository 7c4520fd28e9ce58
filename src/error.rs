//! The one error type of pegrl: every variant names what the user must fix.

use std::fmt;
use std::path::PathBuf;

/// Anything that stops a command. Display gives the message printed to the user.
#[derive(Debug)]
pub enum Error {
    /// A configuration value is missing, unknown or outside its allowed range.
    Config {
        /// The file the value came from (`<defaults>` or `<command line>` otherwise).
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
    /// A command-line argument is invalid.
    Usage(String),
    /// Anything else, with its context.
    Other(String),
}

impl Error {
    /// A configuration error for `field` of `file`.
    pub fn config(
        file: impl Into<String>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Error::Config { file: file.into(), field: field.into(), message: message.into() }
    }

    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }

    /// A parse error in the data file `path`.
    pub fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Format { path: path.into(), message: message.into() }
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
            Error::Usage(message) => write!(f, "{message}"),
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

/// `Ok` when `ok` holds, else the configuration error for `field` of `file`: the one check
/// every `validate` is written with.
pub fn require(file: &str, field: &str, ok: bool, message: impl Into<String>) -> Result<()> {
    if ok { Ok(()) } else { Err(Error::config(file, field, message)) }
}

/// Result with pegrl's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
