//! The toolchain that builds the packaged binaries: cargo-zigbuild with zig as C compiler and
//! linker (both pinned in `fmu-build/zigbuild-requirements.txt`), installed on first use into a
//! venv under `target/tools/`, and reinstalled only when the pins change. zig cross-links every
//! platform from this one Linux machine: against glibc 2.17 on Linux, its MinGW-w64 import
//! libraries on Windows and its libSystem stubs on macOS; the Rust standard library of each
//! target comes from `rustup target add`, run here when a target is missing.

use crate::error::{io, Error};
use crate::venv::ensure_env;
use crate::workspace::{output, root, run, target_dir};
use std::env;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The Cargo profile of the Linux x86-64 binary: release code, fat LTO, one codegen unit, no
/// debug info, no static symbols (the benchmarked build).
pub const PROFILE: &str = "packaged";
/// The profile of every other platform's binary, built in one invocation apart from the Linux
/// x86-64 one: the same settings (fat LTO was measured against thin: see the README).
pub const CROSS_PROFILE: &str = "packaged-cross";
/// The oldest macOS the binaries load on (x86-64; arm64 starts at 11.0 whatever is asked).
const MACOS_DEPLOYMENT_TARGET: &str = "10.12";
/// The universal macOS build cargo-zigbuild makes from the two Apple targets (with `lipo`).
const UNIVERSAL_DARWIN: &str = "universal2-apple-darwin";

/// A platform the FMUs carry a binary for (`--platform NAME`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Platform {
    /// `binaries/linux64/`, glibc 2.17.
    X86_64Linux,
    /// `binaries/win64/`, against the system's C runtime.
    X86_64Windows,
    /// `binaries/aarch64-linux/` (the FMI 3.0 tuple: FMI 2.0 names no Arm folder), glibc 2.17.
    Aarch64Linux,
    /// `binaries/darwin64/` (universal: x86-64 and arm64) and `binaries/aarch64-darwin/` (arm64).
    Darwin,
}

impl Platform {
    /// Every platform, in the order they are built and zipped.
    pub const ALL: [Platform; 4] = [
        Self::X86_64Linux,
        Self::X86_64Windows,
        Self::Aarch64Linux,
        Self::Darwin,
    ];

    /// The name `--platform` takes.
    pub fn name(self) -> &'static str {
        match self {
            Self::X86_64Linux => "x86_64-linux",
            Self::X86_64Windows => "x86_64-windows",
            Self::Aarch64Linux => "aarch64-linux",
            Self::Darwin => "darwin",
        }
    }

    /// The platform called `name`, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// What cargo-zigbuild's `--target` takes (a glibc version suffix pins the symbol set).
    fn zig_target(self) -> &'static str {
        match self {
            Self::X86_64Linux => "x86_64-unknown-linux-gnu.2.17",
            Self::X86_64Windows => "x86_64-pc-windows-gnu",
            Self::Aarch64Linux => "aarch64-unknown-linux-gnu.2.17",
            Self::Darwin => UNIVERSAL_DARWIN,
        }
    }

    /// The Rust targets whose standard library the build needs.
    pub fn rust_targets(self) -> &'static [&'static str] {
        match self {
            Self::X86_64Linux => &["x86_64-unknown-linux-gnu"],
            Self::X86_64Windows => &["x86_64-pc-windows-gnu"],
            Self::Aarch64Linux => &["aarch64-unknown-linux-gnu"],
            Self::Darwin => &["x86_64-apple-darwin", "aarch64-apple-darwin"],
        }
    }

    fn profile(self) -> &'static str {
        match self {
            Self::X86_64Linux => PROFILE,
            _ => CROSS_PROFILE,
        }
    }

    /// `(FMI binaries folder, cargo's output folder, file name there, extension in the FMU)`
    /// of each binary.
    fn outputs(self) -> &'static [Output] {
        match self {
            Self::X86_64Linux => &[("linux64", "x86_64-unknown-linux-gnu", SO, "so")],
            Self::X86_64Windows => {
                &[("win64", "x86_64-pc-windows-gnu", "hdd_servo_fmu.dll", "dll")]
            }
            Self::Aarch64Linux => &[("aarch64-linux", "aarch64-unknown-linux-gnu", SO, "so")],
            Self::Darwin => &[
                ("darwin64", UNIVERSAL_DARWIN, DYLIB, "dylib"),
                ("aarch64-darwin", "aarch64-apple-darwin", DYLIB, "dylib"),
            ],
        }
    }
}

/// `(FMI binaries folder, cargo's output folder, file name there, extension in the FMU)`.
type Output = (&'static str, &'static str, &'static str, &'static str);

const SO: &str = "libhdd_servo_fmu.so";
const DYLIB: &str = "libhdd_servo_fmu.dylib";

impl Platform {
    /// The binaries of the FMI 3.0 FMUs, in the 3.0 platform tuples' folders (FMI 3.0.2
    /// §2.5.1.4): the same files as [`Self::outputs`], macOS as one thin dylib per
    /// architecture (cargo-zigbuild leaves both beside the universal one it joins them into).
    fn fmi3_outputs(self) -> &'static [Output] {
        match self {
            Self::X86_64Linux => &[("x86_64-linux", "x86_64-unknown-linux-gnu", SO, "so")],
            Self::X86_64Windows => &[(
                "x86_64-windows",
                "x86_64-pc-windows-gnu",
                "hdd_servo_fmu.dll",
                "dll",
            )],
            Self::Aarch64Linux => &[("aarch64-linux", "aarch64-unknown-linux-gnu", SO, "so")],
            Self::Darwin => &[
                ("x86_64-darwin", "x86_64-apple-darwin", DYLIB, "dylib"),
                ("aarch64-darwin", "aarch64-apple-darwin", DYLIB, "dylib"),
            ],
        }
    }
}

/// The binaries [`Zigbuild::build`] made for `platforms`, as the FMI 3.0 FMUs take them.
pub fn fmi3_binaries(platforms: &[Platform]) -> Result<Vec<Built>, Error> {
    located(platforms, Platform::fmi3_outputs)
}

/// Every `outputs` file of `platforms`, in the order of [`Platform::ALL`]; each must exist.
fn located(
    platforms: &[Platform],
    outputs: fn(Platform) -> &'static [Output],
) -> Result<Vec<Built>, Error> {
    let mut platforms = platforms.to_vec();
    platforms.sort();
    platforms.dedup();
    let mut built = Vec::new();
    for platform in platforms {
        for &(folder, cargo_dir, file, extension) in outputs(platform) {
            let path = target_dir()
                .join(cargo_dir)
                .join(platform.profile())
                .join(file);
            if !path.is_file() {
                return Err(Error::MissingArtifact { path });
            }
            built.push(Built {
                platform,
                folder,
                extension,
                path,
            });
        }
    }
    Ok(built)
}

/// One built binary and the FMU folder it goes into.
#[derive(Debug, Clone)]
pub struct Built {
    pub platform: Platform,
    /// `binaries/<folder>/` inside the FMU.
    pub folder: &'static str,
    /// `.so`, `.dll` or `.dylib`.
    pub extension: &'static str,
    pub path: PathBuf,
}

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

/// `rustup target add` for the targets of `platforms` that are not installed yet (rustup
/// itself is idempotent, but asking it only for missing ones keeps a warm run offline).
pub fn ensure_rust_targets(platforms: &[Platform]) -> Result<(), Error> {
    let installed = output(Command::new("rustup").args(["target", "list", "--installed"]))?;
    let missing: Vec<&str> = platforms
        .iter()
        .flat_map(|p| p.rust_targets())
        .copied()
        .filter(|t| !installed.lines().any(|line| line.trim() == *t))
        .collect();
    if missing.is_empty() {
        return Ok(());
    }
    run(Command::new("rustup")
        .args(["target", "add"])
        .args(&missing))
}

impl Zigbuild {
    /// The command line of `python -m ziglang`, zig itself, with its cache inside `target/`.
    pub fn zig(&self) -> Command {
        let mut command = Command::new(self.venv.join("bin/python"));
        command
            .args(["-m", "ziglang"])
            .env("ZIG_GLOBAL_CACHE_DIR", tools_dir().join("zig-cache"));
        command
    }

    fn cargo_zigbuild(&self, profile: &str, targets: &[&str]) -> Result<(), Error> {
        let mut command = Command::new(self.venv.join("bin/cargo-zigbuild"));
        command
            .current_dir(root())
            .args(["zigbuild", "--profile", profile])
            .args(["--package", "hdd-servo-fmu", "--lib"]);
        for target in targets {
            command.args(["--target", target]);
        }
        // zig is run as `python -m ziglang` from the same venv; its caches and
        // cargo-zigbuild's wrapper scripts stay inside target/tools/ too.
        command
            .env("CARGO_ZIGBUILD_PYTHON_PATH", self.venv.join("bin/python"))
            .env(
                "CARGO_ZIGBUILD_CACHE_DIR",
                tools_dir().join("zigbuild-cache"),
            )
            .env("ZIG_GLOBAL_CACHE_DIR", tools_dir().join("zig-cache"))
            // macOS: the oldest release each Rust target supports (10.12; Apple Silicon's
            // first, 11.0, for arm64), not zig's default of the newest SDK; and no dylib linked
            // that no symbol comes from (std names libiconv, which the library never calls).
            .env("MACOSX_DEPLOYMENT_TARGET", MACOS_DEPLOYMENT_TARGET);
        for triple in Platform::Darwin.rust_targets() {
            let variable = format!(
                "CARGO_TARGET_{}_RUSTFLAGS",
                triple.to_ascii_uppercase().replace('-', "_")
            );
            command.env(variable, "-Clink-arg=-Wl,-dead_strip_dylibs");
        }
        // The cargo that runs this xtask, as for every other nested build.
        if let Some(cargo) = env::var_os("CARGO") {
            command.env("CARGO", cargo);
        }
        run(&mut command)
    }

    /// Builds the library's cdylib for each of `platforms`: Linux x86-64 on its own in
    /// [`PROFILE`], the others together in one cargo invocation in [`CROSS_PROFILE`] (one
    /// jobserver keeps both cores busy through the single-threaded link steps). Returns every
    /// binary with its FMU folder, in the order of [`Platform::ALL`].
    pub fn build(&self, platforms: &[Platform]) -> Result<Vec<Built>, Error> {
        ensure_rust_targets(platforms)?;
        let mut platforms = platforms.to_vec();
        platforms.sort();
        platforms.dedup();
        for profile in [PROFILE, CROSS_PROFILE] {
            let targets: Vec<&str> = platforms
                .iter()
                .filter(|p| p.profile() == profile)
                .map(|p| p.zig_target())
                .collect();
            if !targets.is_empty() {
                self.cargo_zigbuild(profile, &targets)?;
            }
        }
        located(&platforms, Platform::outputs)
    }

    /// The licences of what the linker adds to the binaries of `platforms` besides Rust code:
    /// zig's own (its compiler-rt routines, on every platform), LLVM's libunwind (which unwinds
    /// a panic to `catch_unwind`; macOS has its unwinder in libSystem) and on Windows the
    /// MinGW-w64 runtime's start-up and support code.
    pub fn runtime_licenses(&self, platforms: &[Platform]) -> Result<Vec<RuntimeLicense>, Error> {
        let linked = |wanted: &[Platform]| platforms.iter().any(|p| wanted.contains(p));
        let mut parts = vec![("zig", "MIT", "LICENSE")];
        if linked(&[
            Platform::X86_64Linux,
            Platform::Aarch64Linux,
            Platform::X86_64Windows,
        ]) {
            parts.push((
                "libunwind (LLVM, as shipped with zig; Linux and Windows binaries)",
                "Apache-2.0 WITH LLVM-exception",
                "lib/libunwind/LICENSE.TXT",
            ));
        }
        if linked(&[Platform::X86_64Windows]) {
            parts.push((
                "mingw-w64 (its C runtime start-up and support code, as shipped with zig; Windows binary)",
                "ZPL-2.1",
                "lib/libc/mingw/COPYING",
            ));
        }
        parts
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fmi3_folders_are_the_standard_tuples_of_the_same_files() {
        let mut folders = Vec::new();
        for platform in Platform::ALL {
            for &(folder, cargo_dir, file, extension) in platform.fmi3_outputs() {
                folders.push(folder);
                // The file of a 2.0 folder too (macOS: the thin arm64 one, or the x86-64
                // slice the universal binary is joined from).
                let shared = platform
                    .outputs()
                    .iter()
                    .any(|o| (o.2, o.3) == (file, extension))
                    && platform.rust_targets().contains(&cargo_dir);
                assert!(shared, "{folder}");
            }
        }
        assert_eq!(
            folders,
            [
                "x86_64-linux",
                "x86_64-windows",
                "aarch64-linux",
                "x86_64-darwin",
                "aarch64-darwin"
            ]
        );
    }

    #[test]
    fn platform_names_round_trip_and_every_binary_has_its_folder() {
        let mut folders = Vec::new();
        for platform in Platform::ALL {
            assert_eq!(Platform::from_name(platform.name()), Some(platform));
            folders.extend(platform.outputs().iter().map(|o| o.0));
        }
        assert_eq!(Platform::from_name("linux64"), None);
        assert_eq!(
            folders,
            [
                "linux64",
                "win64",
                "aarch64-linux",
                "darwin64",
                "aarch64-darwin"
            ]
        );
        // The benchmarked Linux build keeps its profile; the others share the cross one.
        assert_eq!(Platform::X86_64Linux.profile(), PROFILE);
        assert!(Platform::ALL[1..]
            .iter()
            .all(|p| p.profile() == CROSS_PROFILE));
    }
}
