//! Errors are values: every message names the file, the key path or line, and what is allowed.

use std::fmt;
use std::path::{Path, PathBuf};

/// What went wrong, which decides the process exit code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// The user's input (scene file, mesh, command line): exit code 2.
    Input,
    /// Writing results or another run-time failure: exit code 1.
    Runtime,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Error {
    pub kind: ErrorKind,
    /// The file the message is about, when there is one.
    pub file: Option<PathBuf>,
    pub message: String,
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Bad input in `file`; `message` names the key path or line.
    pub fn input(file: &Path, message: impl Into<String>) -> Error {
        Error {
            kind: ErrorKind::Input,
            file: Some(file.to_path_buf()),
            message: message.into(),
        }
    }

    /// Bad input not tied to a file (a command-line value).
    pub fn usage(message: impl Into<String>) -> Error {
        Error {
            kind: ErrorKind::Input,
            file: None,
            message: message.into(),
        }
    }

    pub fn runtime(file: Option<&Path>, message: impl Into<String>) -> Error {
        Error {
            kind: ErrorKind::Runtime,
            file: file.map(Path::to_path_buf),
            message: message.into(),
        }
    }

    pub fn exit_code(&self) -> i32 {
        match self.kind {
            ErrorKind::Input => 2,
            ErrorKind::Runtime => 1,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.file {
            Some(file) => write!(f, "{}: {}", file.display(), self.message),
            None => write!(f, "{}", self.message),
        }
    }
}

impl std::error::Error for Error {}
