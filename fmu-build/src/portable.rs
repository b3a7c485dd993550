//! What the packaged binary asks of the machine that loads it, read from its ELF tables, and
//! the rule it must meet: glibc 2.17 (the manylinux2014 baseline), only the C runtime's shared
//! libraries, no debug info, and every `fmi2…` function exported.

use crate::error::Error;
use object::elf;
use object::read::elf::{ElfFile64, Sym};
use object::Endianness;
use std::collections::BTreeSet;
use std::fmt::Write as _;

/// The newest glibc symbol version the binary may need.
pub const GLIBC_BASELINE: (u32, u32) = (2, 17);

/// The shared libraries a Rust cdylib may link on x86-64 Linux: glibc's parts and the unwinder.
pub const ALLOWED_LIBRARIES: [&str; 7] = [
    "libc.so.6",
    "libm.so.6",
    "libpthread.so.0",
    "libdl.so.2",
    "librt.so.1",
    "libgcc_s.so.1",
    "ld-linux-x86-64.so.2",
];

/// The parts of an ELF shared library that decide where it loads.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct ElfSummary {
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
        let mut summary = Self::default();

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
        for name in wanted_exports {
            if !self.exports.contains(*name) {
                problems.push(format!("does not export `{name}`"));
            }
        }
        if !self.debug_sections.is_empty() {
            problems.push(format!(
                "carries debug info ({})",
                self.debug_sections.join(", ")
            ));
        }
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

/// Reads `binary` and fails unless it meets the rule.
pub fn check(binary: &[u8], wanted_exports: &[&str]) -> Result<ElfSummary, Error> {
    let summary = ElfSummary::read(binary)?;
    let problems = summary.problems(wanted_exports);
    if problems.is_empty() {
        Ok(summary)
    } else {
        Err(Error::NotPortable { problems })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
