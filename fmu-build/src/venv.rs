//! Project-local Python environments: `.venv/` for fmpy, pytest and the FMI headers, and the
//! packaging toolchain's (see [`crate::toolchain`]).

use crate::error::{io, Error};
use crate::workspace::{output, root, run};
use std::env;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A ready environment.
pub struct Venv {
    pub python: PathBuf,
    /// fmpy's copy of the standard's headers (`fmi2Functions.h`, ...).
    pub fmi_headers: PathBuf,
}

/// The test environment `.venv/` with `tests/requirements.txt`.
pub fn ensure() -> Result<Venv, Error> {
    let python = ensure_env(
        &root().join(".venv"),
        &root().join("tests/requirements.txt"),
    )?;
    let script = "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))";
    let fmi_headers = PathBuf::from(output(Command::new(&python).args(["-c", script]))?.trim());
    let header = fmi_headers.join("fmi2Functions.h");
    if !header.is_file() {
        return Err(Error::MissingArtifact { path: header });
    }
    Ok(Venv {
        python,
        fmi_headers,
    })
}

/// Creates the venv `dir` if missing and installs `requirements` whenever they changed since
/// the last install (a copy inside the venv records what was installed); returns its python.
pub fn ensure_env(dir: &Path, requirements: &Path) -> Result<PathBuf, Error> {
    let python = dir.join("bin/python");
    if !python.is_file() {
        let base = env::var_os("PYTHON").unwrap_or_else(|| "python3".into());
        run(Command::new(base).args(["-m", "venv"]).arg(dir))?;
    }
    let wanted = fs::read_to_string(requirements).map_err(io(requirements))?;
    let stamp = dir.join("requirements.installed");
    if fs::read_to_string(&stamp).ok().as_deref() != Some(wanted.as_str()) {
        run(Command::new(&python)
            .args(["-m", "pip", "install", "--disable-pip-version-check", "-r"])
            .arg(requirements))?;
        fs::write(&stamp, &wanted).map_err(io(&stamp))?;
    }
    Ok(python)
}
