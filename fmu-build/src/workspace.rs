//! Where things are in the workspace, and how child commands are run.

use crate::error::Error;
use std::env;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository root (this crate lives in `<root>/fmu-build`).
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("fmu-build sits inside the workspace root")
}

/// Cargo's target directory, honouring `CARGO_TARGET_DIR` as cargo does.
pub fn target_dir() -> PathBuf {
    match env::var_os("CARGO_TARGET_DIR") {
        Some(dir) => root().join(dir),
        None => root().join("target"),
    }
}

/// The cargo that runs this xtask, so nested builds use the same toolchain.
pub fn cargo() -> Command {
    let cargo = env::var_os("CARGO").unwrap_or_else(|| OsString::from("cargo"));
    let mut command = Command::new(cargo);
    command.current_dir(root());
    command
}

/// Runs `command` with inherited stdio, echoing it first; a non-zero exit is an error.
pub fn run(command: &mut Command) -> Result<(), Error> {
    let line = command_line(command);
    println!("$ {line}");
    let status = command.status().map_err(|source| Error::Spawn {
        command: line.clone(),
        source,
    })?;
    if status.success() {
        Ok(())
    } else {
        Err(Error::CommandFailed {
            command: line,
            status,
        })
    }
}

/// Runs `command` and returns its standard output; stderr is passed through.
pub fn output(command: &mut Command) -> Result<String, Error> {
    let line = command_line(command);
    let out = command
        .stderr(std::process::Stdio::inherit())
        .output()
        .map_err(|source| Error::Spawn {
            command: line.clone(),
            source,
        })?;
    if out.status.success() {
        Ok(String::from_utf8_lossy(&out.stdout).into_owned())
    } else {
        Err(Error::CommandFailed {
            command: line,
            status: out.status,
        })
    }
}

/// The command as a shell-like line, paths shown relative to the root where possible.
pub fn command_line(command: &Command) -> String {
    let show = |s: &std::ffi::OsStr| {
        let p = Path::new(s);
        p.strip_prefix(root())
            .unwrap_or(p)
            .to_string_lossy()
            .into_owned()
    };
    let program = command.get_program();
    let is_cargo = env::var_os("CARGO").is_some_and(|cargo| cargo == program);
    let mut line = if is_cargo {
        "cargo".to_owned()
    } else {
        show(program)
    };
    for arg in command.get_args() {
        line.push(' ');
        line.push_str(&show(arg));
    }
    line
}

/// `path` relative to the root, for messages.
pub fn relative(path: &Path) -> &Path {
    path.strip_prefix(root()).unwrap_or(path)
}
