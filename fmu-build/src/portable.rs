//! What each packaged binary asks of the machine that loads it, read from its tables with the
//! `object` crate, and the rule it must meet. Every binary: the right architecture, every
//! `fmi2…` function exported, no debug info, only the system's own libraries. ELF (Linux
//! x86-64 and Arm): glibc 2.17 (the manylinux2014 baseline) at most. PE (Windows): only DLLs
//! every Windows 10 has, no MinGW or MSVC runtime DLL. Mach-O (macOS): only libSystem, the
//! minimum macOS version stated and at most the Rust target's default.

use crate::error::Error;
use crate::toolchain::Platform;
use object::elf;
use object::macho;
use object::read::elf::{ElfFile64, Sym};
use object::read::macho::{FatArch, LoadCommandVariant, MachOFatFile32, MachOFile64};
use object::read::pe::PeFile64;
use object::{Architecture, Endianness, FileKind, Object, ObjectSection};
use std::collections::BTreeSet;
use std::fmt::Write as _;

/// The newest glibc symbol version the binary may need.
pub const GLIBC_BASELINE: (u32, u32) = (2, 17);

/// The shared libraries a Rust cdylib may link on Linux: glibc's parts and the unwinder.
pub const ALLOWED_LIBRARIES: [&str; 8] = [
    "libc.so.6",
    "libm.so.6",
    "libpthread.so.0",
    "libdl.so.2",
    "librt.so.1",
    "libgcc_s.so.1",
    "ld-linux-x86-64.so.2",
    "ld-linux-aarch64.so.1",
];

/// The parts of an ELF shared library that decide where it loads.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct ElfSummary {
    /// `e_machine`: `EM_X86_64`, `EM_AARCH64`, …
    pub machine: u16,
    /// `DT_NEEDED`: the shared libraries it links.
    pub needed: Vec<String>,
    /// Every symbol version it requires (`SHT_GNU_VERNEED`), e.g. `GLIBC_2.14`.
    pub required_versions: BTreeSet<String>,
    /// Undefined, non-weak dynamic symbols without a version: resolved from anything, or nothing.
    pub unversioned_imports: Vec<String>,
    /// Defined global dynamic symbols.
    pub exports: BTreeSet<String>,
    /// `.debug_*` sections.
    pub debug_sections: Vec<String>,
}

impl ElfSummary {
    /// Reads the tables of a 64-bit ELF file.
    pub fn read(data: &[u8]) -> Result<Self, Error> {
        let bad = |e: object::read::Error| Error::Elf(e.to_string());
        let file = ElfFile64::<Endianness>::parse(data).map_err(bad)?;
        let endian = file.endian();
        let sections = file.elf_section_table();
        let text = |bytes: &[u8]| String::from_utf8_lossy(bytes).into_owned();
        let mut summary = Self {
            machine: file.elf_header().e_machine.get(endian),
            ..Self::default()
        };

        let dynamic = sections.dynamic_table(endian, data).map_err(bad)?;
        for entry in dynamic.iter() {
            if entry.tag == elf::DT_NEEDED {
                summary
                    .needed
                    .push(text(dynamic.string(entry).map_err(bad)?));
            }
        }
        if let Some((mut needs, link)) = sections.gnu_verneed(endian, data).map_err(bad)? {
            let strings = sections.strings(endian, data, link).map_err(bad)?;
            while let Some((_, mut auxes)) = needs.next().map_err(bad)? {
                while let Some(aux) = auxes.next().map_err(bad)? {
                    let name = aux.name(endian, strings).map_err(bad)?;
                    summary.required_versions.insert(text(name));
                }
            }
        }
        let symbols = sections
            .symbols(endian, data, elf::SHT_DYNSYM)
            .map_err(bad)?;
        let versions = sections.versions(endian, data).map_err(bad)?;
        for (index, symbol) in symbols.enumerate() {
            let name = text(symbols.symbol_name(endian, symbol).map_err(bad)?);
            if name.is_empty() {
                continue;
            }
            let versioned = versions
                .as_ref()
                .is_some_and(|v| v.version_index(endian, index).index() > elf::VER_NDX_GLOBAL);
            let bind = symbol.st_bind();
            if symbol.is_undefined(endian) {
                if bind != elf::STB_WEAK && !versioned {
                    summary.unversioned_imports.push(name);
                }
            } else if bind == elf::STB_GLOBAL {
                summary.exports.insert(name);
            }
        }
        for section in sections.iter() {
            let name = text(sections.section_name(endian, section).map_err(bad)?);
            if name.starts_with(".debug") {
                summary.debug_sections.push(name);
            }
        }
        Ok(summary)
    }

    /// The newest `GLIBC_x.y` version required, if any.
    pub fn newest_glibc(&self) -> Option<(u32, u32)> {
        self.required_versions
            .iter()
            .filter_map(|v| glibc_version(v))
            .max()
    }

    /// Everything that keeps the binary from loading on a glibc-2.17 system, or ships what it
    /// should not; empty when it is portable.
    pub fn problems(&self, wanted_exports: &[&str]) -> Vec<String> {
        let mut problems = Vec::new();
        for version in &self.required_versions {
            match glibc_version(version) {
                Some(v) if v > GLIBC_BASELINE => {
                    problems.push(format!("needs {version}, newer than glibc 2.17"));
                }
                Some(_) => {}
                // libgcc_s versions its symbols GCC_x.y; anything else comes from a library
                // outside the allowlist, which is reported below.
                None if version.starts_with("GCC_") => {}
                None => problems.push(format!("needs symbol version {version}")),
            }
        }
        for library in &self.needed {
            if !ALLOWED_LIBRARIES.contains(&library.as_str()) {
                problems.push(format!("links {library}, not part of the C runtime"));
            }
        }
        for symbol in &self.unversioned_imports {
            problems.push(format!("imports `{symbol}` without a version and not weak"));
        }
        missing_exports(&mut problems, &self.exports, wanted_exports);
        debug_info(&mut problems, &self.debug_sections);
        problems
    }

    /// A readelf-like summary for the packaging log.
    pub fn describe(&self) -> String {
        let mut out = String::new();
        let newest = self
            .newest_glibc()
            .map_or("none".to_owned(), |(a, b)| format!("{a}.{b}"));
        let _ = write!(
            out,
            "needs glibc ≤ {newest} ({}); links {}; exports {} symbols; {} debug sections",
            self.required_versions
                .iter()
                .cloned()
                .collect::<Vec<_>>()
                .join(" "),
            self.needed.join(" "),
            self.exports.len(),
            self.debug_sections.len()
        );
        out
    }
}

/// `GLIBC_2.14` → `(2, 14)`; `None` for any other version name.
pub fn glibc_version(name: &str) -> Option<(u32, u32)> {
    let rest = name.strip_prefix("GLIBC_")?;
    let mut parts = rest.split('.');
    let major = parts.next()?.parse().ok()?;
    let minor = parts.next()?.parse().ok()?;
    Some((major, minor))
}

/// Reads the ELF `binary` and fails unless it meets the Linux rule.
#[cfg(test)]
pub fn check(binary: &[u8], wanted_exports: &[&str]) -> Result<ElfSummary, Error> {
    let summary = ElfSummary::read(binary)?;
    let problems = summary.problems(wanted_exports);
    if problems.is_empty() {
        Ok(summary)
    } else {
        Err(Error::NotPortable { problems })
    }
}

/// Checks the binary for `binaries/<folder>/` of `platform` against its rule; returns a
/// one-line description for the packaging log, or every problem found.
pub fn check_binary(
    platform: Platform,
    folder: &str,
    binary: &[u8],
    wanted_exports: &[&str],
) -> Result<String, Error> {
    let (problems, description) = match platform {
        Platform::X86_64Linux | Platform::Aarch64Linux => {
            let summary = ElfSummary::read(binary)?;
            let (machine, name) = if platform == Platform::X86_64Linux {
                (elf::EM_X86_64, "x86-64")
            } else {
                (elf::EM_AARCH64, "AArch64")
            };
            let mut problems = summary.problems(wanted_exports);
            if summary.machine != machine {
                problems.insert(
                    0,
                    format!("is for ELF machine {}, not {name}", summary.machine),
                );
            }
            (problems, format!("ELF {name}; {}", summary.describe()))
        }
        Platform::X86_64Windows => {
            let summary = PeSummary::read(binary)?;
            (summary.problems(wanted_exports), summary.describe())
        }
        Platform::Darwin => {
            let summary = MachOSummary::read(binary)?;
            let architectures = darwin_architectures(folder);
            (
                summary.problems(architectures, wanted_exports),
                summary.describe(),
            )
        }
    };
    if problems.is_empty() {
        Ok(description)
    } else {
        Err(Error::NotPortable { problems })
    }
}

/// The slices a macOS binary in `binaries/<folder>/` must hold: FMI 2.0's `darwin64` is
/// universal, FMI 3.0 has one folder per architecture (`x86_64-darwin`, `aarch64-darwin`).
fn darwin_architectures(folder: &str) -> &'static [Architecture] {
    match folder {
        "darwin64" => &[Architecture::X86_64, Architecture::Aarch64],
        "x86_64-darwin" => &[Architecture::X86_64],
        _ => &[Architecture::Aarch64],
    }
}

fn read_error(e: object::read::Error) -> Error {
    Error::Elf(e.to_string())
}

fn lossy(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// The DLLs a Windows binary may import: the kernel's and the C runtime's, which every
/// Windows 10 and later ships (the Rust standard library takes `ProcessPrng` from
/// `bcryptprimitives.dll` and `WaitOnAddress` from the `api-ms-win-core-synch` set).
/// Not allowed: a MinGW runtime DLL (`libgcc_s_seh-1.dll`, `libwinpthread-1.dll`) or the MSVC
/// redistributable (`vcruntime140.dll`), which a plain Windows lacks.
pub const WINDOWS_DLLS: [&str; 8] = [
    "kernel32.dll",
    "ntdll.dll",
    "msvcrt.dll",
    "ucrtbase.dll",
    "bcryptprimitives.dll",
    "advapi32.dll",
    "ws2_32.dll",
    "userenv.dll",
];
/// Prefixes of the API-set DLLs Windows resolves to its own system DLLs.
const WINDOWS_API_SETS: [&str; 2] = ["api-ms-win-core-", "api-ms-win-crt-"];

/// The parts of a 64-bit PE DLL that decide where it loads.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct PeSummary {
    pub architecture: Option<Architecture>,
    /// The DLLs it imports from, lower case.
    pub dlls: BTreeSet<String>,
    /// How many functions it imports.
    pub imported_functions: usize,
    pub exports: BTreeSet<String>,
    /// `.debug_*` sections, and a CodeView record naming a PDB.
    pub debug_sections: Vec<String>,
}

impl PeSummary {
    /// Reads the tables of a PE32+ file.
    pub fn read(data: &[u8]) -> Result<Self, Error> {
        let file = PeFile64::parse(data).map_err(read_error)?;
        let mut summary = Self {
            architecture: Some(file.architecture()),
            ..Self::default()
        };
        for import in file.imports().map_err(read_error)? {
            summary
                .dlls
                .insert(lossy(import.library()).to_ascii_lowercase());
            summary.imported_functions += 1;
        }
        for export in file.exports().map_err(read_error)? {
            summary.exports.insert(lossy(export.name()));
        }
        for section in file.sections() {
            let name = section.name().map_err(read_error)?;
            if name.starts_with(".debug") {
                summary.debug_sections.push(name.to_owned());
            }
        }
        if let Some(pdb) = file.pdb_info().map_err(read_error)? {
            summary
                .debug_sections
                .push(format!("CodeView {}", lossy(pdb.path())));
        }
        Ok(summary)
    }

    /// Everything that keeps the DLL from loading on a plain Windows, or ships what it should
    /// not; empty when it is portable.
    pub fn problems(&self, wanted_exports: &[&str]) -> Vec<String> {
        let mut problems = Vec::new();
        if self.architecture != Some(Architecture::X86_64) {
            problems.push(format!("is for {:?}, not x86-64", self.architecture));
        }
        for dll in &self.dlls {
            let system = WINDOWS_DLLS.contains(&dll.as_str())
                || WINDOWS_API_SETS.iter().any(|set| dll.starts_with(set));
            if !system {
                problems.push(format!("imports {dll}, not part of Windows"));
            }
        }
        missing_exports(&mut problems, &self.exports, wanted_exports);
        debug_info(&mut problems, &self.debug_sections);
        problems
    }

    /// A one-line summary for the packaging log.
    pub fn describe(&self) -> String {
        format!(
            "PE x86-64; imports {} functions from {}; exports {} symbols; {} debug sections",
            self.imported_functions,
            self.dlls.iter().cloned().collect::<Vec<_>>().join(" "),
            self.exports.len(),
            self.debug_sections.len()
        )
    }
}

/// The only library a macOS binary may link: the C runtime, kernel and unwinder in one.
pub const LIBSYSTEM: &str = "/usr/lib/libSystem.B.dylib";

/// The newest minimum macOS version a slice may state: the Rust targets' defaults (10.12 for
/// x86-64, 11.0 for Apple Silicon, whose first release it is).
pub fn macos_ceiling(architecture: Architecture) -> (u32, u32, u32) {
    if architecture == Architecture::Aarch64 {
        (11, 0, 0)
    } else {
        (10, 12, 0)
    }
}

/// One architecture's Mach-O dylib.
#[derive(Debug, PartialEq, Eq)]
pub struct MachOSlice {
    pub architecture: Architecture,
    /// `LC_LOAD_DYLIB` and kin: the libraries it links.
    pub dylibs: Vec<String>,
    /// The minimum macOS version (`LC_BUILD_VERSION` or `LC_VERSION_MIN_MACOSX`).
    pub min_macos: Option<(u32, u32, u32)>,
    /// The C names of its external symbols (`_f` is C's `f`; others are left out).
    pub exports: BTreeSet<String>,
    /// Sections of the `__DWARF` segment.
    pub debug_sections: Vec<String>,
}

/// A Mach-O dylib: one slice, or several in a universal ("fat") file.
#[derive(Debug, PartialEq, Eq)]
pub struct MachOSummary {
    pub universal: bool,
    pub slices: Vec<MachOSlice>,
}

/// `xxxx.yy.zz` in nibbles, as Mach-O encodes versions.
fn macho_version(encoded: u32) -> (u32, u32, u32) {
    (encoded >> 16, (encoded >> 8) & 0xff, encoded & 0xff)
}

impl MachOSlice {
    fn read(data: &[u8]) -> Result<Self, Error> {
        let file = MachOFile64::<Endianness>::parse(data).map_err(read_error)?;
        let endian = file.endian();
        let mut slice = Self {
            architecture: file.architecture(),
            dylibs: Vec::new(),
            min_macos: None,
            exports: BTreeSet::new(),
            debug_sections: Vec::new(),
        };
        let mut commands = file.macho_load_commands().map_err(read_error)?;
        while let Some(command) = commands.next().map_err(read_error)? {
            match command.variant().map_err(read_error)? {
                LoadCommandVariant::Dylib(dylib) => {
                    let name = command
                        .string(endian, dylib.dylib.name)
                        .map_err(read_error)?;
                    slice.dylibs.push(lossy(name));
                }
                LoadCommandVariant::BuildVersion(build)
                    if build.platform.get(endian) == macho::PLATFORM_MACOS =>
                {
                    slice.min_macos = Some(macho_version(build.minos.get(endian)));
                }
                LoadCommandVariant::VersionMin(min)
                    if command.cmd() == macho::LC_VERSION_MIN_MACOSX =>
                {
                    slice.min_macos = Some(macho_version(min.version.get(endian)));
                }
                _ => {}
            }
        }
        // A C function `f` is the symbol `_f` (what `dlsym(handle, "f")` looks up); a symbol
        // without the underscore is no C function of that name.
        for export in file.exports().map_err(read_error)? {
            if let Some(name) = export.name().strip_prefix(b"_") {
                slice.exports.insert(lossy(name));
            }
        }
        for section in file.sections() {
            if section.segment_name().map_err(read_error)? == Some("__DWARF") {
                slice
                    .debug_sections
                    .push(section.name().map_err(read_error)?.to_owned());
            }
        }
        Ok(slice)
    }
}

impl MachOSummary {
    /// Reads a thin 64-bit Mach-O file or every slice of a universal one.
    pub fn read(data: &[u8]) -> Result<Self, Error> {
        match FileKind::parse(data).map_err(read_error)? {
            FileKind::MachO64 => Ok(Self {
                universal: false,
                slices: vec![MachOSlice::read(data)?],
            }),
            FileKind::MachOFat32 => {
                let fat = MachOFatFile32::parse(data).map_err(read_error)?;
                let slices = fat
                    .arches()
                    .iter()
                    .map(|arch| MachOSlice::read(arch.data(data).map_err(read_error)?))
                    .collect::<Result<_, _>>()?;
                Ok(Self {
                    universal: true,
                    slices,
                })
            }
            other => Err(Error::Elf(format!("{other:?} is not a Mach-O dylib"))),
        }
    }

    /// Everything that keeps it from loading on macOS for `architectures`, or ships what it
    /// should not; empty when it is portable.
    pub fn problems(&self, architectures: &[Architecture], wanted_exports: &[&str]) -> Vec<String> {
        let mut problems = Vec::new();
        let found: Vec<Architecture> = self.slices.iter().map(|s| s.architecture).collect();
        if found != architectures {
            problems.push(format!("holds {found:?}, not {architectures:?}"));
        }
        for slice in &self.slices {
            let arch = slice.architecture;
            for dylib in &slice.dylibs {
                if dylib != LIBSYSTEM {
                    problems.push(format!("{arch:?} links {dylib}, not libSystem"));
                }
            }
            match slice.min_macos {
                None => problems.push(format!("{arch:?} states no minimum macOS version")),
                Some(min) if min > macos_ceiling(arch) => {
                    problems.push(format!(
                        "{arch:?} needs macOS {min:?}, newer than the target's default"
                    ));
                }
                Some(_) => {}
            }
            let mut own = Vec::new();
            missing_exports(&mut own, &slice.exports, wanted_exports);
            debug_info(&mut own, &slice.debug_sections);
            problems.extend(own.into_iter().map(|p| format!("{arch:?} {p}")));
        }
        problems
    }

    /// A one-line summary for the packaging log.
    pub fn describe(&self) -> String {
        let slices: Vec<String> = self
            .slices
            .iter()
            .map(|s| {
                let (a, b, c) = s.min_macos.unwrap_or_default();
                format!(
                    "{:?}: macOS ≥ {a}.{b}.{c}, links {}, exports {} symbols, {} debug sections",
                    s.architecture,
                    s.dylibs.join(" "),
                    s.exports.len(),
                    s.debug_sections.len()
                )
            })
            .collect();
        let kind = if self.universal { "universal" } else { "thin" };
        format!("Mach-O {kind}; {}", slices.join("; "))
    }
}

fn missing_exports(problems: &mut Vec<String>, exports: &BTreeSet<String>, wanted: &[&str]) {
    for name in wanted {
        if !exports.contains(*name) {
            problems.push(format!("does not export `{name}`"));
        }
    }
}

fn debug_info(problems: &mut Vec<String>, sections: &[String]) {
    if !sections.is_empty() {
        problems.push(format!("carries debug info ({})", sections.join(", ")));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::binary_fixtures::{universal, Dll, Dylib, MinMacos};
    use object::pe;

    #[test]
    fn each_macos_folder_wants_its_slices() {
        assert_eq!(
            darwin_architectures("darwin64"),
            [Architecture::X86_64, Architecture::Aarch64]
        );
        assert_eq!(
            darwin_architectures("x86_64-darwin"),
            [Architecture::X86_64]
        );
        assert_eq!(
            darwin_architectures("aarch64-darwin"),
            [Architecture::Aarch64]
        );
        // A thin x86-64 slice where the universal binary belongs is refused.
        let thin = MachOSummary {
            universal: false,
            slices: vec![MachOSlice {
                architecture: Architecture::X86_64,
                dylibs: vec![LIBSYSTEM.to_owned()],
                min_macos: Some((10, 12, 0)),
                exports: ["fmi3DoStep".to_owned()].into(),
                debug_sections: Vec::new(),
            }],
        };
        assert!(thin
            .problems(darwin_architectures("x86_64-darwin"), &["fmi3DoStep"])
            .is_empty());
        assert_eq!(
            thin.problems(darwin_architectures("darwin64"), &["fmi3DoStep"]),
            ["holds [X86_64], not [X86_64, Aarch64]"]
        );
    }

    #[test]
    fn glibc_versions_compare_numerically() {
        assert_eq!(glibc_version("GLIBC_2.2.5"), Some((2, 2)));
        assert_eq!(glibc_version("GLIBC_2.17"), Some((2, 17)));
        assert!(glibc_version("GLIBC_2.34") > Some(GLIBC_BASELINE));
        assert!(glibc_version("GLIBC_2.3") < Some(GLIBC_BASELINE));
        assert_eq!(glibc_version("GCC_3.0"), None);
        assert_eq!(glibc_version("GLIBC_PRIVATE"), None);
    }

    #[test]
    fn every_rule_is_reported() {
        let summary = ElfSummary {
            needed: vec!["libc.so.6".into(), "libstdc++.so.6".into()],
            required_versions: ["GLIBC_2.2.5", "GLIBC_2.34", "GCC_3.0", "GLIBCXX_3.4"]
                .map(String::from)
                .into(),
            unversioned_imports: vec!["pthread_key_create".into()],
            exports: ["fmi2DoStep".to_owned()].into(),
            debug_sections: vec![".debug_info".into()],
            ..ElfSummary::default()
        };
        let problems = summary.problems(&["fmi2DoStep", "fmi2Reset"]);
        assert_eq!(
            problems,
            [
                "needs symbol version GLIBCXX_3.4",
                "needs GLIBC_2.34, newer than glibc 2.17",
                "links libstdc++.so.6, not part of the C runtime",
                "imports `pthread_key_create` without a version and not weak",
                "does not export `fmi2Reset`",
                "carries debug info (.debug_info)",
            ]
        );
        assert_eq!(summary.newest_glibc(), Some((2, 34)));
    }

    /// Every function the packaged binary must export: the 44 `fmi2…` and the 3.0 set.
    fn wanted() -> Vec<&'static str> {
        crate::fmi2::all_functions()
            .chain(crate::fmi3::ALL_FUNCTIONS)
            .collect()
    }

    /// The problems `check_binary` reports for `binary` in `binaries/<folder>/`, none if it
    /// passes (and then its description must name the format).
    fn reported(platform: Platform, folder: &str, binary: &[u8]) -> Vec<String> {
        match check_binary(platform, folder, binary, &wanted()) {
            Ok(description) => {
                assert!(
                    description.starts_with("PE x86-64") || description.starts_with("Mach-O"),
                    "{description}"
                );
                Vec::new()
            }
            Err(Error::NotPortable { problems }) => problems,
            Err(other) => panic!("{folder}: not read: {other}"),
        }
    }

    fn windows(dll: &Dll) -> Vec<String> {
        reported(Platform::X86_64Windows, "win64", &dll.bytes())
    }

    #[test]
    fn a_dll_that_breaks_one_windows_rule_is_refused_for_that_rule() {
        let good = Dll::portable(&wanted());
        assert_eq!(windows(&good), Vec::<String>::new());
        let summary = PeSummary::read(&good.bytes()).unwrap();
        assert_eq!(summary.exports.len(), wanted().len());
        assert_eq!(summary.imported_functions, 2);

        let arm = Dll {
            machine: pe::IMAGE_FILE_MACHINE_ARM64,
            ..good.clone()
        };
        assert_eq!(windows(&arm), ["is for Some(Aarch64), not x86-64"]);

        // The MinGW runtime DLLs a gcc-linked build needs and the MSVC redistributable's: a
        // plain Windows has none of them. Names compare case-blind, as Windows loads them.
        for (dll, name) in [
            ("libgcc_s_seh-1.dll", "libgcc_s_seh-1.dll"),
            ("LIBWINPTHREAD-1.DLL", "libwinpthread-1.dll"),
            ("libstdc++-6.dll", "libstdc++-6.dll"),
            ("VCRUNTIME140.dll", "vcruntime140.dll"),
        ] {
            let mut bad = good.clone();
            bad.imports
                .push((dll.into(), vec!["_Unwind_Resume".into()]));
            assert_eq!(
                windows(&bad),
                [format!("imports {name}, not part of Windows")]
            );
        }

        for missing in ["fmi2DoStep", "fmi3GetFloat64", "fmi3UpdateDiscreteStates"] {
            let mut bad = good.clone();
            bad.exports.retain(|e| e != missing);
            assert_eq!(windows(&bad), [format!("does not export `{missing}`")]);
        }

        let dwarf = Dll {
            debug_section: true,
            ..good.clone()
        };
        assert_eq!(windows(&dwarf), ["carries debug info (.debug_info)"]);
        let pdb = Dll {
            pdb: Some("C:\\build\\hdd_servo_fmu.pdb".into()),
            ..good.clone()
        };
        assert_eq!(
            windows(&pdb),
            ["carries debug info (CodeView C:\\build\\hdd_servo_fmu.pdb)"]
        );

        // Several faults at once: each is reported.
        let worst = Dll {
            machine: pe::IMAGE_FILE_MACHINE_I386,
            exports: Vec::new(),
            debug_section: true,
            ..good
        };
        let problems = windows(&worst);
        assert_eq!(problems.len(), 1 + wanted().len() + 1, "{problems:?}");
        assert_eq!(problems[0], "is for Some(I386), not x86-64");
    }

    fn macos(folder: &str, binary: &[u8]) -> Vec<String> {
        reported(Platform::Darwin, folder, binary)
    }

    fn x86_64() -> Dylib {
        Dylib::portable(macho::CPU_TYPE_X86_64, &wanted())
    }

    fn arm64() -> Dylib {
        Dylib::portable(macho::CPU_TYPE_ARM64, &wanted())
    }

    fn fat(x86_64: &Dylib, arm64: &Dylib) -> Vec<u8> {
        universal(&[
            (macho::CPU_TYPE_X86_64, x86_64.bytes()),
            (macho::CPU_TYPE_ARM64, arm64.bytes()),
        ])
    }

    #[test]
    fn a_dylib_that_breaks_one_macos_rule_is_refused_for_that_rule() {
        assert_eq!(
            macos("aarch64-darwin", &arm64().bytes()),
            Vec::<String>::new()
        );
        assert_eq!(
            macos("x86_64-darwin", &x86_64().bytes()),
            Vec::<String>::new()
        );
        assert_eq!(
            macos("darwin64", &fat(&x86_64(), &arm64())),
            Vec::<String>::new()
        );
        let summary = MachOSummary::read(&fat(&x86_64(), &arm64())).unwrap();
        assert!(summary.universal);
        assert_eq!(summary.slices[1].min_macos, Some((11, 0, 0)));
        assert_eq!(summary.slices[0].exports.len(), wanted().len());

        // Architecture: the wrong thin slice, a universal file where a thin one belongs, a
        // universal file that lacks a slice.
        assert_eq!(
            macos("aarch64-darwin", &x86_64().bytes()),
            ["holds [X86_64], not [Aarch64]"]
        );
        assert_eq!(
            macos("x86_64-darwin", &fat(&x86_64(), &arm64())),
            ["holds [X86_64, Aarch64], not [X86_64]"]
        );
        let arm_only = universal(&[(macho::CPU_TYPE_ARM64, arm64().bytes())]);
        assert_eq!(
            macos("darwin64", &arm_only),
            ["holds [Aarch64], not [X86_64, Aarch64]"]
        );

        // Only libSystem: libc++, a framework or a Homebrew library are refused, in the
        // slice that links it.
        for path in [
            "/usr/lib/libc++.1.dylib",
            "/System/Library/Frameworks/CoreFoundation.framework/Versions/A/CoreFoundation",
            "/opt/homebrew/lib/libgcc_s.1.dylib",
        ] {
            let mut bad = x86_64();
            bad.dylibs.push(path.into());
            assert_eq!(
                macos("darwin64", &fat(&bad, &arm64())),
                [format!("X86_64 links {path}, not libSystem")]
            );
        }

        // The minimum macOS: stated in either load command, and no newer than the target's.
        let with = |dylib: Dylib, min_macos| Dylib { min_macos, ..dylib };
        assert_eq!(
            macos("aarch64-darwin", &with(arm64(), MinMacos::Unstated).bytes()),
            ["Aarch64 states no minimum macOS version"]
        );
        let ios = MinMacos::BuildVersion(macho::PLATFORM_IOS, (11, 0, 0));
        assert_eq!(
            macos("aarch64-darwin", &with(arm64(), ios).bytes()),
            ["Aarch64 states no minimum macOS version"]
        );
        let sonoma = MinMacos::BuildVersion(macho::PLATFORM_MACOS, (14, 0, 0));
        assert_eq!(
            macos("aarch64-darwin", &with(arm64(), sonoma).bytes()),
            ["Aarch64 needs macOS (14, 0, 0), newer than the target's default"]
        );
        let old_style = |v| with(x86_64(), MinMacos::VersionMin(v)).bytes();
        assert_eq!(
            macos("x86_64-darwin", &old_style((10, 12, 0))),
            Vec::<String>::new()
        );
        assert_eq!(
            macos("x86_64-darwin", &old_style((10, 13, 0))),
            ["X86_64 needs macOS (10, 13, 0), newer than the target's default"]
        );
        // 11.0 is right for arm64 and too new for the x86-64 slice of the same file.
        let big_sur = MinMacos::BuildVersion(macho::PLATFORM_MACOS, (11, 0, 0));
        assert_eq!(
            macos("darwin64", &fat(&with(x86_64(), big_sur), &arm64())),
            ["X86_64 needs macOS (11, 0, 0), newer than the target's default"]
        );

        // The exports: a missing function, and one without C's leading underscore (which
        // `dlsym` would not find).
        let mut bad = arm64();
        bad.symbols.retain(|s| s != "_fmi3DoStep");
        assert_eq!(
            macos("darwin64", &fat(&x86_64(), &bad)),
            ["Aarch64 does not export `fmi3DoStep`"]
        );
        let mut bad = arm64();
        for symbol in &mut bad.symbols {
            if symbol == "_fmi2GetReal" {
                *symbol = "fmi2GetReal".into();
            }
        }
        assert_eq!(
            macos("aarch64-darwin", &bad.bytes()),
            ["Aarch64 does not export `fmi2GetReal`"]
        );

        let dwarf = Dylib {
            dwarf: true,
            ..x86_64()
        };
        assert_eq!(
            macos("darwin64", &fat(&dwarf, &arm64())),
            ["X86_64 carries debug info (__debug_info)"]
        );

        // An ELF file where a dylib belongs is not read as one.
        let elf = std::fs::read(std::env::current_exe().unwrap()).unwrap();
        let err = check_binary(Platform::Darwin, "darwin64", &elf, &wanted()).unwrap_err();
        assert!(err.to_string().contains("is not a Mach-O dylib"), "{err}");
    }

    /// This test executable is linked by the host toolchain against the host's glibc (2.36 on
    /// the project's machines), so the reader must find a version above the baseline in it.
    #[test]
    fn the_reader_sees_a_host_built_binary_needs_a_newer_glibc() {
        let exe = std::fs::read(std::env::current_exe().unwrap()).unwrap();
        let summary = ElfSummary::read(&exe).unwrap();
        assert!(
            summary.needed.iter().any(|l| l == "libc.so.6"),
            "{summary:?}"
        );
        assert!(summary.required_versions.contains("GLIBC_2.2.5"));
        let newest = summary.newest_glibc().unwrap();
        assert!(newest > GLIBC_BASELINE, "{}", summary.describe());
        assert!(!summary.problems(&[]).is_empty());
    }
}
