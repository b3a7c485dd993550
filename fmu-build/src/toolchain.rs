//! The toolchain that builds the packaged binary against glibc 2.17: cargo-zigbuild with zig as
//! linker (both pinned in `fmu-build/zigbuild-requirements.txt`), installed on first use into a
//! venv under `target/tools/`, and reinstalled only when the pins change.

use crate::error::{io, Error};
use crate::venv::ensure_env;
use crate::workspace::{output, root, run, target_dir};
use std::env;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Cargo's target triple plus the glibc version zig links against (manylinux2014's baseline).
pub const TARGET: &str = "x86_64-unknown-linux-gnu.2.17";
/// The triple cargo itself sees, which names the output folder.
const CARGO_TRIPLE: &str = "x86_64-unknown-linux-gnu";
/// The Cargo profile of the packaged binary: release code, no debug info, no static symbols.
pub const PROFILE: &str = "packaged";

/// An installed toolchain.
pub struct Zigbuild {
    venv: PathBuf,
    /// The `ziglang` package: zig itself, its licence and the runtime sources it links.
    zig_dir: PathBuf,
}

/// Where the toolchain and zig's cache live (inside `target/`, so `cargo clean` resets them).
pub fn tools_dir() -> PathBuf {
    target_dir().join("tools")
}

/// Installs the pinned toolchain if it is missing or its pins changed.
pub fn ensure() -> Result<Zigbuild, Error> {
    let venv = tools_dir().join("zigbuild");
    let python = ensure_env(&venv, &root().join("fmu-build/zigbuild-requirements.txt"))?;
    let script = "import ziglang, os; print(os.path.dirname(ziglang.__file__))";
    let zig_dir = PathBuf::from(output(Command::new(&python).args(["-c", script]))?.trim());
    Ok(Zigbuild { venv, zig_dir })
}

impl Zigbuild {
    /// Builds the library's cdylib for [`TARGET`] in the [`PROFILE`] profile; returns its path.
    pub fn build_library(&self) -> Result<PathBuf, Error> {
        let mut command = Command::new(self.venv.join("bin/cargo-zigbuild"));
        command
            .current_dir(root())
            .args(["zigbuild", "--profile", PROFILE])
            .args(["--package", "hdd-servo-fmu", "--lib", "--target", TARGET])
            // zig is run as `python -m ziglang` from the same venv; its caches and
            // cargo-zigbuild's wrapper scripts stay inside target/tools/ too.
            .env("CARGO_ZIGBUILD_PYTHON_PATH", self.venv.join("bin/python"))
            .env(
                "CARGO_ZIGBUILD_CACHE_DIR",
                tools_dir().join("zigbuild-cache"),
            )
            .env("ZIG_GLOBAL_CACHE_DIR", tools_dir().join("zig-cache"));
        // The cargo that runs this xtask, as for every other nested build.
        if let Some(cargo) = env::var_os("CARGO") {
            command.env("CARGO", cargo);
        }
        run(&mut command)?;
        let library = target_dir()
            .join(CARGO_TRIPLE)
            .join(PROFILE)
            .join("libhdd_servo_fmu.so");
        if library.is_file() {
            Ok(library)
        } else {
            Err(Error::MissingArtifact { path: library })
        }
    }

    /// The licences of what the linker adds to the binary besides Rust code: zig's own (its
    /// compiler-rt routines) and LLVM's libunwind, which unwinds a panic to `catch_unwind`.
    pub fn runtime_licenses(&self) -> Result<Vec<RuntimeLicense>, Error> {
        let wanted = [
            ("zig", "MIT", "LICENSE"),
            (
                "libunwind (LLVM, as shipped with zig)",
                "Apache-2.0 WITH LLVM-exception",
                "lib/libunwind/LICENSE.TXT",
            ),
        ];
        wanted
            .into_iter()
            .map(|(component, license, file)| {
                let path = self.zig_dir.join(file);
                let text = std::fs::read_to_string(&path).map_err(io(&path))?;
                Ok(RuntimeLicense {
                    component,
                    license,
                    file_name: Path::new(file)
                        .file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default(),
                    text,
                })
            })
            .collect()
    }
}

/// One licence text of a toolchain runtime part linked into the binary.
pub struct RuntimeLicense {
    pub component: &'static str,
    pub license: &'static str,
    pub file_name: String,
    pub text: String,
}
