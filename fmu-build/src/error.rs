//! Why an xtask failed: one enum for every subcommand, so `main` reports any of them alike.

use std::fmt;
use std::io;
use std::path::PathBuf;
use std::process::ExitStatus;

#[derive(Debug)]
pub enum Error {
    Io {
        path: PathBuf,
        source: io::Error,
    },
    Spawn {
        command: String,
        source: io::Error,
    },
    CommandFailed {
        command: String,
        status: ExitStatus,
    },
    /// A committed generated file differs from what `cargo xtask codegen` would write.
    Stale {
        path: PathBuf,
    },
    HeaderConfig {
        path: PathBuf,
        message: String,
    },
    Header(cbindgen::Error),
    /// The generated header cannot be made self-contained C (e.g. rustdoc with no C form).
    HeaderDoc {
        text: String,
    },
    /// A type of the generated header differs from the standard's (first differing line).
    HeaderTypesDiffer {
        standard: String,
        generated: String,
    },
    Zip {
        path: PathBuf,
        source: zip::result::ZipError,
    },
    MissingArtifact {
        path: PathBuf,
    },
    NativeLoop(hdd_servo_fmu::closed_loop::LoopError),
    NoTestsCollected {
        runner: &'static str,
    },
    UnknownStage(String),
    Unpack(hdd_fmi_master::UnpackError),
    /// The test stage's Rust sweep failed.
    Sweep(Box<dyn std::error::Error>),
    StageFailed {
        stage: &'static str,
        source: Box<Error>,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Spawn { command, source } => write!(f, "cannot run `{command}`: {source}"),
            Self::CommandFailed { command, status } => write!(f, "`{command}` failed ({status})"),
            Self::Stale { path } => write!(
                f,
                "`{}` is stale: run `cargo xtask codegen` and commit",
                path.display()
            ),
            Self::HeaderConfig { path, message } => write!(f, "{}: {message}", path.display()),
            Self::Header(e) => write!(f, "cbindgen: {e}"),
            Self::HeaderDoc { text } => write!(f, "include/hdd_servo.h: {text}"),
            Self::HeaderTypesDiffer {
                standard,
                generated,
            } => write!(
                f,
                "include/hdd_servo.h defines a type unlike the standard: `{generated}`, \
                 the standard's headers give `{standard}`"
            ),
            Self::Zip { path, source } => write!(f, "{}: {source}", path.display()),
            Self::MissingArtifact { path } => write!(f, "expected `{}` to exist", path.display()),
            Self::NativeLoop(e) => write!(f, "native closed loop: {e}"),
            Self::NoTestsCollected { runner } => write!(f, "{runner} collected no tests"),
            Self::UnknownStage(s) => write!(f, "unknown test stage `{s}`"),
            Self::Unpack(e) => e.fmt(f),
            Self::Sweep(e) => write!(f, "the test sweep: {e}"),
            Self::StageFailed { stage, source } => write!(f, "stage `{stage}` failed: {source}"),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io { source, .. } | Self::Spawn { source, .. } => Some(source),
            Self::Header(e) => Some(e),
            Self::Zip { source, .. } => Some(source),
            Self::NativeLoop(e) => Some(e),
            Self::Sweep(e) => Some(e.as_ref()),
            Self::Unpack(e) => Some(e),
            Self::StageFailed { source, .. } => Some(source.as_ref()),
            _ => None,
        }
    }
}

/// Attaches the path to an I/O error.
pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(io::Error) -> Error {
    let path = path.into();
    move |source| Error::Io { path, source }
}
