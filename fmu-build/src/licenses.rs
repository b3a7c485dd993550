//! `documentation/licenses/` of every FMU: the licence texts of everything linked into its
//! binary, generated from the dependency graph.
//!
//! Linked are the crates `cargo tree -e normal,no-proc-macro` lists for the library on the
//! packaged platforms' targets (their union: `safe_arch` is x86's only, `libc` macOS's): its
//! normal dependencies, transitively, with the features cargo resolves for that build;
//! not dev- or build-dependencies, not proc-macro crates (they run in the compiler), not optional
//! dependencies left off (which `cargo metadata`'s graph still lists). `cargo metadata` gives each
//! crate's licence, authors and source folder, whose `LICENSE*`/`LICENCE*`/`COPYING*`/
//! `UNLICENSE*`/`NOTICE*` files are its texts. A crate that ships none under MIT or Apache-2.0
//! gets the project's copy of that standard text with the crate's authors as copyright holders;
//! any other licence without a file is an error. The Rust standard library and what the linker
//! adds on each packaged platform (zig's compiler-rt, LLVM's libunwind, MinGW-w64's runtime
//! start-up code on Windows) are listed too.

use crate::error::{io, Error};
use crate::toolchain::{Platform, RuntimeLicense, Zigbuild};
use crate::workspace::{cargo, output, root};
use serde::Deserialize;
use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

/// Where the texts go inside the FMU.
pub const LICENSES_DIR: &str = "documentation/licenses";
/// The index of the folder: one line per component.
pub const INDEX: &str = "README.txt";
/// The package whose binary is packaged.
const LIBRARY: &str = "hdd-servo-fmu";
/// The Linux x86-64 target, whose graph the tests compare the others' with.
#[cfg(test)]
const PLATFORM: &str = "x86_64-unknown-linux-gnu";

#[derive(Debug, Deserialize)]
pub struct Metadata {
    packages: Vec<Package>,
}

#[derive(Debug, Deserialize)]
struct Package {
    name: String,
    version: String,
    license: Option<String>,
    license_file: Option<String>,
    authors: Vec<String>,
    manifest_path: PathBuf,
}

impl Package {
    fn folder(&self) -> &Path {
        self.manifest_path.parent().unwrap_or(Path::new("."))
    }

    /// `name-version`, the crate's folder inside `documentation/licenses/`.
    fn slug(&self) -> String {
        format!("{}-{}", self.name, self.version)
    }
}

/// Every package of the workspace's graph, on every platform: licence, authors, source folder.
pub fn read_metadata() -> Result<Metadata, Error> {
    let json = output(cargo().args(["metadata", "--format-version", "1", "--locked"]))?;
    serde_json::from_str(&json).map_err(|e| Error::Metadata(e.to_string()))
}

/// `(name, version)` of the library and of every crate built into it on Linux x86-64, as cargo
/// resolves them.
#[cfg(test)]
fn linked_crates() -> Result<BTreeSet<(String, String)>, Error> {
    linked_crates_on(PLATFORM)
}

/// The crates built into the library on every Rust target of `platforms`, merged.
fn linked_crates_of(platforms: &[Platform]) -> Result<BTreeSet<(String, String)>, Error> {
    let mut crates = BTreeSet::new();
    for target in platforms.iter().flat_map(|p| p.rust_targets()) {
        crates.extend(linked_crates_on(target)?);
    }
    Ok(crates)
}

/// `(name, version)` of the library and of every crate built into it for the Rust target
/// `target`, as cargo resolves them.
fn linked_crates_on(target: &str) -> Result<BTreeSet<(String, String)>, Error> {
    let tree = output(cargo().args([
        "tree",
        "--locked",
        "--package",
        LIBRARY,
        "--edges",
        "normal,no-proc-macro",
        "--target",
        target,
        "--prefix",
        "none",
        "--format",
        "{p}",
    ]))?;
    parse_tree(&tree)
}

/// Lines such as `nalgebra v0.35.0`, `hdd-servo-fmu v0.1.0 (/path)`, `serde v1.0.230 (*)`.
fn parse_tree(tree: &str) -> Result<BTreeSet<(String, String)>, Error> {
    tree.lines()
        .filter(|line| !line.trim().is_empty())
        .map(|line| {
            let mut words = line.split_whitespace();
            let name = words.next().unwrap_or_default();
            let version = words.next().and_then(|v| v.strip_prefix('v'));
            match version {
                Some(version) => Ok((name.to_owned(), version.to_owned())),
                None => Err(Error::Metadata(format!(
                    "unexpected `cargo tree` line {line:?}"
                ))),
            }
        })
        .collect()
}

impl Metadata {
    /// The packages of `crates`, sorted by name and version; an error names one not found.
    fn packages_of(&self, crates: &BTreeSet<(String, String)>) -> Result<Vec<&Package>, Error> {
        crates
            .iter()
            .map(|(name, version)| {
                self.packages
                    .iter()
                    .find(|p| p.name == *name && p.version == *version)
                    .ok_or_else(|| {
                        Error::Metadata(format!("{name} {version} is not in `cargo metadata`"))
                    })
            })
            .collect()
    }
}

/// The folder under `documentation/licenses/` of every crate linked into the library.
#[cfg(test)]
pub fn linked_folders() -> Result<Vec<String>, Error> {
    Ok(read_metadata()?
        .packages_of(&linked_crates()?)?
        .into_iter()
        .map(Package::slug)
        .collect())
}

/// One licence text as it goes into the FMU.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LicenseText {
    pub file_name: String,
    pub text: String,
    /// Whether the crate shipped it, or it is the project's copy of the standard text.
    pub shipped: bool,
}

/// The project's own copies of the standard texts, for crates that ship none.
pub struct StandardTexts {
    /// The MIT permission notice and disclaimer, after the copyright line.
    mit_terms: String,
    apache: String,
}

impl StandardTexts {
    /// From `LICENSE-MIT` and `LICENSE-APACHE` at the repository root.
    pub fn load() -> Result<Self, Error> {
        let read = |name: &str| {
            let path = root().join(name);
            fs::read_to_string(&path).map_err(io(&path))
        };
        let mit = read("LICENSE-MIT")?;
        let mit_terms = mit
            .split_once("\n\n")
            .and_then(|(_, rest)| rest.split_once("\n\n"))
            .map(|(_, terms)| terms.to_owned())
            .ok_or_else(|| Error::Metadata("LICENSE-MIT has no copyright paragraph".into()))?;
        Ok(Self {
            mit_terms,
            apache: read("LICENSE-APACHE")?,
        })
    }

    /// Texts for a crate that ships no licence file, with its authors as copyright holders.
    fn fallback(&self, name: &str, license: &str, authors: &[String]) -> Vec<LicenseText> {
        let holders = if authors.is_empty() {
            format!("the {name} authors")
        } else {
            authors.join(", ")
        };
        let ids = spdx_ids(license);
        let mut texts = Vec::new();
        if ids.contains("MIT") {
            texts.push(LicenseText {
                file_name: "LICENSE-MIT".into(),
                text: format!(
                    "MIT License\n\nCopyright (c) {holders}\n\n{}",
                    self.mit_terms
                ),
                shipped: false,
            });
        }
        if ids.contains("Apache-2.0") {
            texts.push(LicenseText {
                file_name: "LICENSE-APACHE".into(),
                text: format!("Copyright {holders}\n\n{}", self.apache),
                shipped: false,
            });
        }
        texts
    }
}

/// The licence identifiers an SPDX expression names (`MIT OR Apache-2.0`, `MIT/Apache-2.0`).
fn spdx_ids(expression: &str) -> BTreeSet<&str> {
    expression
        .split(|c: char| c.is_whitespace() || matches!(c, '(' | ')' | '/'))
        .filter(|t| !t.is_empty() && !matches!(*t, "OR" | "AND" | "WITH"))
        .collect()
}

/// Whether a file name is a licence text, notice or copying permission.
fn is_license_file(name: &str) -> bool {
    let upper = name.to_ascii_uppercase();
    ["LICENSE", "LICENCE", "COPYING", "UNLICENSE", "NOTICE"]
        .iter()
        .any(|prefix| upper.starts_with(prefix))
}

/// The licence texts in `folder` (and the manifest's `license-file`), sorted by name.
fn shipped_texts(folder: &Path, license_file: Option<&str>) -> Result<Vec<LicenseText>, Error> {
    let mut paths: BTreeSet<PathBuf> = BTreeSet::new();
    for entry in fs::read_dir(folder).map_err(io(folder))? {
        let entry = entry.map_err(io(folder))?;
        let is_file = entry.file_type().map_err(io(entry.path()))?.is_file();
        if is_file && is_license_file(&entry.file_name().to_string_lossy()) {
            paths.insert(entry.path());
        }
    }
    if let Some(file) = license_file {
        paths.insert(folder.join(file));
    }
    paths
        .into_iter()
        .map(|path| {
            let text = fs::read_to_string(&path).map_err(io(&path))?;
            let file_name = path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            Ok(LicenseText {
                file_name,
                text,
                shipped: true,
            })
        })
        .collect()
}

/// One component linked into the binary and its texts.
#[derive(Debug)]
pub struct Component {
    /// Its folder under `documentation/licenses/`.
    pub folder: String,
    pub description: String,
    pub license: String,
    pub copyright: String,
    pub texts: Vec<LicenseText>,
}

/// Every crate linked into the library, with its texts; an error names a crate without any.
pub fn crate_components(
    metadata: &Metadata,
    crates: &BTreeSet<(String, String)>,
    standard: &StandardTexts,
) -> Result<Vec<Component>, Error> {
    metadata
        .packages_of(crates)?
        .into_iter()
        .map(|package| {
            let license = package.license.clone().unwrap_or_default();
            let mut texts = shipped_texts(package.folder(), package.license_file.as_deref())?;
            if texts.is_empty() {
                texts = standard.fallback(&package.name, &license, &package.authors);
            }
            if texts.iter().all(|t| t.text.trim().is_empty()) {
                return Err(Error::NoLicenseText {
                    package: package.slug(),
                    license,
                });
            }
            Ok(Component {
                folder: package.slug(),
                description: format!("crate {} {}", package.name, package.version),
                license,
                copyright: package.authors.join(", "),
                texts,
            })
        })
        .collect()
}

/// The Rust standard library (std, core, alloc and the crates std links), which every Rust
/// binary contains; dual licensed like the Rust project, whose texts are the standard ones.
fn standard_library(standard: &StandardTexts) -> Component {
    let authors = ["The Rust Project Developers".to_owned()];
    Component {
        folder: "rust-std".into(),
        description: "the Rust standard library (std, core, alloc and the crates std links)".into(),
        license: "MIT OR Apache-2.0".into(),
        copyright: authors.join(", "),
        texts: standard.fallback("Rust", "MIT OR Apache-2.0", &authors),
    }
}

fn runtime_component(runtime: RuntimeLicense) -> Component {
    let folder = runtime
        .component
        .split_whitespace()
        .next()
        .unwrap_or("runtime");
    Component {
        folder: format!("toolchain-{folder}"),
        description: format!("{}, added by the linker", runtime.component),
        license: runtime.license.into(),
        copyright: "see the text".into(),
        texts: vec![LicenseText {
            file_name: runtime.file_name,
            text: runtime.text,
            shipped: true,
        }],
    }
}

/// Everything for `documentation/licenses/` of FMUs with the binaries of `platforms`:
/// `(path inside the FMU, contents)`, index first.
pub fn bundle(
    toolchain: &Zigbuild,
    platforms: &[Platform],
) -> Result<Vec<(String, String)>, Error> {
    let standard = StandardTexts::load()?;
    let crates = linked_crates_of(platforms)?;
    let mut components = crate_components(&read_metadata()?, &crates, &standard)?;
    components.push(standard_library(&standard));
    for runtime in toolchain.runtime_licenses(platforms)? {
        components.push(runtime_component(runtime));
    }
    Ok(files(&components))
}

/// The index and the texts of `components`.
pub fn files(components: &[Component]) -> Vec<(String, String)> {
    let mut index = String::from(
        "Licences of everything linked into the binaries under binaries/, generated by \
         `cargo xtask package-fmu` from the dependency graph (`cargo tree` on every packaged \
         platform's target, `cargo metadata`).\n\
         One block per component: its folder here, licence, authors (from its metadata) and files.\n\
         A file marked (standard text) is the project's copy of that licence: the component \
         ships none, and its copyright holders are taken from its Cargo metadata.\n",
    );
    let mut out = Vec::new();
    for component in components {
        let _ = write!(
            index,
            "\n{}/\n  {}\n  licence: {}\n  authors: {}\n",
            component.folder,
            component.description,
            component.license,
            if component.copyright.is_empty() {
                "see the files"
            } else {
                &component.copyright
            }
        );
        for text in &component.texts {
            let mark = if text.shipped { "" } else { " (standard text)" };
            let _ = writeln!(index, "  file: {}{mark}", text.file_name);
            out.push((
                format!("{LICENSES_DIR}/{}/{}", component.folder, text.file_name),
                text.text.clone(),
            ));
        }
    }
    out.insert(0, (format!("{LICENSES_DIR}/{INDEX}"), index));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(crates: &BTreeSet<(String, String)>) -> BTreeSet<&str> {
        crates.iter().map(|(name, _)| name.as_str()).collect()
    }

    #[test]
    fn linked_crates_are_the_normal_graph_without_proc_macros_or_unused_options() {
        let crates = linked_crates().unwrap();
        let linked = names(&crates);
        for expected in [
            "hdd-servo-fmu",
            "nalgebra",
            "serde",
            "postcard",
            "sha2",
            "memchr",
        ] {
            assert!(linked.contains(expected), "{expected} missing: {linked:?}");
        }
        // Proc macros and what only they need run in the compiler; the xtask's crates are not
        // the library's; nalgebra's glam conversions and postcard's embedded-io are optional
        // dependencies this build leaves off, though `cargo metadata`'s graph lists them.
        for absent in [
            "serde_derive",
            "syn",
            "quote",
            "cbindgen",
            "zip",
            "fmu-build",
            "glam",
            "embedded-io",
        ] {
            assert!(
                !linked.contains(absent),
                "{absent} is not linked: {linked:?}"
            );
        }
        assert!(read_metadata().unwrap().packages_of(&crates).is_ok());
    }

    /// The FMUs' one licence folder covers every binary: the union of the targets' graphs,
    /// which differ (x86's SIMD crate, macOS's libc bindings).
    #[test]
    fn the_licensed_crates_are_every_packaged_platforms() {
        let all = linked_crates_of(&Platform::ALL).unwrap();
        for platform in Platform::ALL {
            for target in platform.rust_targets() {
                assert!(
                    linked_crates_on(target).unwrap().is_subset(&all),
                    "{target}"
                );
            }
        }
        let has =
            |crates: &BTreeSet<(String, String)>, name: &str| crates.iter().any(|(n, _)| n == name);
        let arm_mac = linked_crates_on("aarch64-apple-darwin").unwrap();
        assert!(has(&all, "safe_arch") && !has(&arm_mac, "safe_arch"));
        assert!(has(&arm_mac, "libc") && !has(&linked_crates().unwrap(), "libc"));
        assert!(read_metadata().unwrap().packages_of(&all).is_ok());
    }

    #[test]
    fn cargo_tree_lines_are_parsed_and_duplicates_merged() {
        let tree = "hdd-servo-fmu v0.1.0 (/src)\nserde v1.0.230\nserde v1.0.230 (*)\n\n";
        let crates = parse_tree(tree).unwrap();
        assert_eq!(
            crates,
            BTreeSet::from([
                ("hdd-servo-fmu".to_owned(), "0.1.0".to_owned()),
                ("serde".to_owned(), "1.0.230".to_owned())
            ])
        );
        assert!(parse_tree("warning: nothing to print\n").is_err());
    }

    #[test]
    fn spdx_expressions_name_their_licences() {
        assert_eq!(
            spdx_ids("(MIT OR Apache-2.0) AND Unicode-3.0"),
            BTreeSet::from(["MIT", "Apache-2.0", "Unicode-3.0"])
        );
        assert_eq!(
            spdx_ids("MIT/Apache-2.0"),
            BTreeSet::from(["MIT", "Apache-2.0"])
        );
        assert!(spdx_ids("Apache-2.0 WITH LLVM-exception").contains("LLVM-exception"));
    }

    #[test]
    fn a_crate_without_files_gets_the_standard_text_with_its_authors() {
        let standard = StandardTexts::load().unwrap();
        let authors = ["Ada <ada@example.org>".to_owned()];
        let texts = standard.fallback("quiet", "MIT OR Apache-2.0", &authors);
        assert_eq!(texts.len(), 2);
        assert!(texts[0]
            .text
            .starts_with("MIT License\n\nCopyright (c) Ada <ada@example.org>\n\nPermission"));
        assert!(!texts[0].text.contains("hdd-servo-fmu"));
        assert!(texts[1].text.contains("Apache License"));
        assert!(texts.iter().all(|t| !t.shipped));
        // Nothing honest to write for a licence the project has no text of.
        assert!(standard.fallback("odd", "Zlib", &authors).is_empty());
    }

    #[test]
    fn the_project_copyright_is_the_one_in_the_model_description() {
        let mit = fs::read_to_string(root().join("LICENSE-MIT")).unwrap();
        assert_eq!(
            mit.lines().nth(2),
            Some(hdd_servo_fmu::fmi::description::COPYRIGHT)
        );
    }

    #[test]
    fn every_linked_crate_has_a_shipped_text_and_the_index_lists_it() {
        let metadata = read_metadata().unwrap();
        let crates = linked_crates().unwrap();
        let standard = StandardTexts::load().unwrap();
        let components = crate_components(&metadata, &crates, &standard).unwrap();
        let files = files(&components);
        let index = &files[0].1;
        for package in metadata.packages_of(&crates).unwrap() {
            let folder = format!("{LICENSES_DIR}/{}/", package.slug());
            let texts: Vec<_> = files
                .iter()
                .filter(|(p, _)| p.starts_with(&folder))
                .collect();
            assert!(!texts.is_empty(), "no licence text for {}", package.slug());
            assert!(texts.iter().all(|(_, t)| !t.trim().is_empty()));
            assert!(index.contains(&format!("\n{}/\n", package.slug())));
        }
        // The project's own licence, from its root.
        let own = format!(
            "{LICENSES_DIR}/{LIBRARY}-{}/",
            hdd_servo_fmu::fmi::description::VERSION
        );
        assert!(files.iter().any(|(p, _)| *p == format!("{own}LICENSE-MIT")));
        assert!(files
            .iter()
            .any(|(p, _)| *p == format!("{own}LICENSE-APACHE")));
    }
}
