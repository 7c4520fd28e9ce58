//! The folders named on the command line, checked before any work starts, so that every
//! command says the same words for the same mistake and exits 1 (a folder it may not
//! read or write, as README's "Output and exit status" says): a folder to read that does
//! not exist, or that is a file; a folder to write that is a file, named with its flag
//! rather than with the operating system's bare "File exists (os error 17)".

use pegrl::error::{Error, Result};
use std::io::ErrorKind;
use std::path::Path;

/// What a command reads from a reproduction folder (`compare`, `merge`, `robustness`,
/// `check --reuse`, `budget --baseline`).
pub(crate) const REPRODUCTION: &str = "reproduction folder";

/// Refuse `dir`, the folder of `what` a command reads, unless it is a folder.
pub(crate) fn existing_folder(dir: &Path, what: &str) -> Result<()> {
    if dir.is_dir() {
        return Ok(());
    }
    let (kind, message) = match dir.exists() {
        false => (ErrorKind::NotFound, format!("no such {what}")),
        true => (ErrorKind::NotADirectory, format!("is a file, not a {what}")),
    };
    Err(Error::io(dir, std::io::Error::new(kind, message)))
}

/// Refuse `dir`, the folder that option `flag` names for a command to write into, when it
/// exists and is not a folder (a missing one is created by the command).
pub(crate) fn output_folder(dir: &Path, flag: &str) -> Result<()> {
    if !dir.exists() || dir.is_dir() {
        return Ok(());
    }
    Err(Error::io(
        dir,
        std::io::Error::new(
            ErrorKind::AlreadyExists,
            format!("exists and is not a folder: {flag} names the folder to write into"),
        ),
    ))
}

/// [`output_folder`] of `--out`, when given.
pub(crate) fn output(out: Option<&Path>) -> Result<()> {
    out.map_or(Ok(()), |dir| output_folder(dir, "--out"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_folder_and_a_file_are_told_apart_and_name_the_path() {
        let tmp = tempfile::TempDir::new().unwrap();
        let file = tmp.path().join("f");
        std::fs::write(&file, "").unwrap();
        let missing = tmp.path().join("m");
        assert!(existing_folder(tmp.path(), REPRODUCTION).is_ok());
        let e = existing_folder(&missing, REPRODUCTION).unwrap_err().to_string();
        assert_eq!(e, format!("{}: no such reproduction folder", missing.display()));
        let e = existing_folder(&file, REPRODUCTION).unwrap_err().to_string();
        assert_eq!(e, format!("{}: is a file, not a reproduction folder", file.display()));
        assert!(output_folder(&missing, "--out").is_ok() && output(None).is_ok());
        let e = output_folder(&file, "--dir").unwrap_err().to_string();
        assert!(e.starts_with(&file.display().to_string()) && e.contains("--dir"), "{e}");
        assert!(e.contains("exists and is not a folder"), "{e}");
    }
}
