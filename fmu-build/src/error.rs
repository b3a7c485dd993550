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
    /// Two runs that must write the same file did not.
    ResultsDiffer {
        left: PathBuf,
        right: PathBuf,
    },
    /// The ELF tables of the binary could not be read.
    Elf(String),
    /// The binary would not load on a glibc-2.17 system, or ships what it should not.
    NotPortable {
        problems: Vec<String>,
    },
    /// `cargo metadata` gave an unexpected graph.
    Metadata(String),
    /// A crate linked into the binary has no licence text to ship.
    NoLicenseText {
        package: String,
        license: String,
    },
    /// A packaged binary's run on another platform failed its check.
    CrossRun {
        platform: String,
        problem: String,
    },
    NoTestsCollected {
        runner: &'static str,
    },
    UnknownStage(String),
    Unpack(hdd_fmi_master::UnpackError),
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
            Self::ResultsDiffer { left, right } => {
                write!(f, "{} and {} differ", left.display(), right.display())
            }
            Self::Elf(e) => write!(f, "cannot read the binary's tables: {e}"),
            Self::NotPortable { problems } => {
                write!(
                    f,
                    "the packaged binary is not portable: {}",
                    problems.join("; ")
                )
            }
            Self::Metadata(e) => write!(f, "cargo metadata: {e}"),
            Self::NoLicenseText { package, license } => write!(
                f,
                "{package} ({license}) ships no licence file and has no standard text here"
            ),
            Self::CrossRun { platform, problem } => write!(f, "the {platform} run: {problem}"),
            Self::NoTestsCollected { runner } => write!(f, "{runner} collected no tests"),
            Self::UnknownStage(s) => write!(f, "unknown test stage `{s}`"),
            Self::Unpack(e) => e.fmt(f),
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
