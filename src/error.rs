//! The library's error type. `main` maps each kind to an exit code: a
//! regression found by the nightly gate is 1, the user's mistakes (a bad file,
//! a bad argument) are 2, the environment and outputs (no GL, MuJoCo failing,
//! a file that cannot be written or encoded) are 3.

use std::path::{Path, PathBuf};

/// Everything that can go wrong in edgegrasp, with enough context for a one-line message.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file given by the user is missing, unreadable or malformed.
    #[error("{}: {message}", path.display())]
    Input { path: PathBuf, message: String },
    /// A bad value that is not tied to one file (a camera name, a resolution).
    #[error("{0}")]
    Usage(String),
    /// MuJoCo refused a model or reported a problem, in MuJoCo's own words.
    #[error("MuJoCo: {0}")]
    MuJoCo(String),
    /// No off-screen OpenGL context could be made.
    #[error("off-screen OpenGL: {0}")]
    Gl(String),
    /// The nightly gate found a significant drop (or a crashed scene).
    #[error("{0}")]
    Regression(String),
    /// An external detector could not be started, or exited twice.
    #[error("{0}")]
    External(String),
    /// Encoding an output (a picture, a CSV) failed.
    #[error("{0}")]
    Output(String),
    /// Writing results failed.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

impl Error {
    pub fn input(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Input {
            path: path.as_ref().to_path_buf(),
            message: message.into(),
        }
    }

    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }

    /// The process exit code for this error (README, 'Exit codes').
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input { .. } | Error::Usage(_) => 2,
            Error::Regression(_) => 1,
            Error::MuJoCo(_)
            | Error::Gl(_)
            | Error::External(_)
            | Error::Io { .. }
            | Error::Output(_) => 3,
        }
    }

    /// The error's kind in one word, as tables and summaries name it.
    pub fn kind(&self) -> &'static str {
        match self {
            Error::Input { .. } => "input",
            Error::Usage(_) => "usage",
            Error::MuJoCo(_) => "mujoco",
            Error::Gl(_) => "gl",
            Error::Regression(_) => "regression",
            Error::External(_) => "external",
            Error::Output(_) => "output",
            Error::Io { .. } => "io",
        }
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
