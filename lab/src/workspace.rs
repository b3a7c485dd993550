//! Where the lab finds the workspace, and the packaged FMUs it is handed.
//!
//! The lab never builds or packages: `cargo xtask reproduce` / `sweep` package the FMUs and
//! pass their folder as `--fmu-dir`. Run alone (`cargo run --release -p hdd-lab -- …`), it
//! takes `target/fmu/` of the workspace, which `cargo xtask package-fmu` writes.

use hdd_fmi_master::fmi3_loop::Fmu3Loop;
use hdd_fmi_master::{FmuLoop, MasterError};
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The repository root (this crate lives in `<root>/lab`).
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("lab sits inside the workspace root")
}

/// `target/fmu/` of the workspace: where `cargo xtask package-fmu` writes the FMUs.
pub fn default_fmu_dir() -> PathBuf {
    root().join("target").join("fmu")
}

/// `--fmu-dir`, shared by the commands that run the FMUs.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct FmuDir {
    /// Folder with the packaged FMUs (HddPlant.fmu, HddAdaptiveController.fmu,
    /// HddPidController.fmu; the FMI 3.0 ones in its fmi3/) [default: target/fmu/ in the
    /// workspace]
    #[arg(long = "fmu-dir", value_name = "DIR")]
    dir: Option<PathBuf>,
}

/// Why the FMUs could not be opened.
#[derive(Debug)]
pub enum OpenError {
    /// No packaged FMUs where they were looked for.
    NotPackaged(PathBuf),
    Scratch {
        path: PathBuf,
        source: std::io::Error,
    },
    Master(MasterError),
}

impl fmt::Display for OpenError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotPackaged(dir) => write!(
                f,
                "no packaged FMUs in {}: run `cargo xtask package-fmu` first (`cargo xtask \
                 reproduce` and `cargo xtask sweep` package them themselves)",
                dir.display()
            ),
            Self::Scratch { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Master(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for OpenError {}

impl FmuDir {
    /// The FMUs in `dir`.
    #[cfg(test)]
    pub fn at(dir: PathBuf) -> Self {
        Self { dir: Some(dir) }
    }

    pub fn path(&self) -> PathBuf {
        self.dir.clone().unwrap_or_else(default_fmu_dir)
    }

    /// The three FMUs loaded, unpacked into a folder of this process alone (several lab
    /// processes may run at once, e.g. the Dask workers' chunks).
    pub fn open(&self) -> Result<Opened<FmuLoop>, OpenError> {
        Self::open_with(self.path(), FmuLoop::open)
    }

    /// The FMI 3.0 FMUs of `fmi3/` (the plant, the plain and the clocked controllers), loaded
    /// in the same way.
    pub fn open3(&self) -> Result<Opened<Fmu3Loop>, OpenError> {
        Self::open_with(self.path().join("fmi3"), Fmu3Loop::open)
    }

    fn open_with<L>(
        dir: PathBuf,
        open: impl FnOnce(&Path, &Path) -> Result<L, MasterError>,
    ) -> Result<Opened<L>, OpenError> {
        if !dir.join("HddPlant.fmu").is_file() {
            return Err(OpenError::NotPackaged(dir));
        }
        let scratch = Scratch::new()?;
        let fmus = open(&dir, &scratch.0).map_err(OpenError::Master)?;
        Ok(Opened {
            fmus,
            _scratch: scratch,
        })
    }
}

/// Loaded FMUs (a [`FmuLoop`] or a [`Fmu3Loop`]) and the folder they were unpacked into,
/// removed after they are unloaded.
pub struct Opened<L> {
    // Declared first, so dropped (and the binaries unloaded) before the folder goes.
    pub fmus: L,
    _scratch: Scratch,
}

/// A folder under the system's temporary one, removed on drop.
struct Scratch(PathBuf);

impl Scratch {
    fn new() -> Result<Self, OpenError> {
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let path = std::env::temp_dir().join(format!(
            "hdd-lab-{}-{}",
            std::process::id(),
            NEXT.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&path).map_err(|source| OpenError::Scratch {
            path: path.clone(),
            source,
        })?;
        Ok(Self(path))
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[cfg(test)]
pub mod tests {
    use super::*;

    /// The packaged FMUs for the tests: `HDD_FMU_DIR` (which `cargo xtask test` sets after
    /// packaging them), or the workspace's `target/fmu/`.
    pub fn packaged() -> PathBuf {
        let dir = std::env::var_os("HDD_FMU_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(default_fmu_dir);
        assert!(
            dir.join("HddPlant.fmu").is_file(),
            "no FMUs in {}: run `cargo xtask package-fmu` (or `cargo xtask test`) first",
            dir.display()
        );
        dir
    }

    #[test]
    fn a_folder_without_fmus_is_refused_with_what_to_run() {
        let missing = FmuDir {
            dir: Some(std::env::temp_dir().join("hdd-lab-no-fmus-here")),
        };
        let message = missing.open().err().expect("refused").to_string();
        assert!(
            message.contains("hdd-lab-no-fmus-here") && message.contains("package-fmu"),
            "{message}"
        );
    }

    #[test]
    fn each_opening_unpacks_into_its_own_folder_removed_afterwards() {
        let fmus = FmuDir {
            dir: Some(packaged()),
        };
        let (a, b) = (fmus.open().unwrap(), fmus.open().unwrap());
        let (da, db) = (a._scratch.0.clone(), b._scratch.0.clone());
        assert_ne!(da, db);
        assert!(da.join("HddPlant").is_dir(), "{}", da.display());
        drop(a);
        assert!(!da.exists() && db.is_dir());
    }
}
