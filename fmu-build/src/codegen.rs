//! `cargo xtask codegen [--check]`: the committed generated files, and their freshness tests.
//!
//! Generated: `modelDescription/<modelIdentifier>.xml` (FMI 2.0) and
//! `modelDescription/fmi3/<modelIdentifier>.xml` (FMI 3.0), from the variable tables, and
//! `include/hdd_servo.h` (cbindgen over the `extern "C"` exports).

use crate::error::{io, Error};
use crate::header;
use crate::models::{self, FmuModel};
use crate::workspace::{relative, root};
use std::fs;
use std::path::{Path, PathBuf};

/// Where the C header is written, relative to the root.
pub const HEADER_PATH: &str = "include/hdd_servo.h";

/// Whether generated files are written or only compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Write,
    Check,
}

/// A file `cargo xtask codegen` owns: its path relative to the root and its contents.
pub struct GeneratedFile {
    pub path: PathBuf,
    pub contents: String,
}

/// `cargo xtask codegen [--check]`: writes the generated files, or with `check` only reports
/// the stale ones.
pub fn run(check: bool) -> Result<(), Error> {
    let mode = if check { Mode::Check } else { Mode::Write };
    for file in generated_files()? {
        let written = ensure_file(root(), &file, mode)?;
        let state = if written { "written" } else { "up to date" };
        println!("{}: {state}", file.path.display());
    }
    Ok(())
}

/// Every generated file, freshly generated.
pub fn generated_files() -> Result<Vec<GeneratedFile>, Error> {
    let mut files: Vec<GeneratedFile> = models::all()
        .iter()
        .chain(&models::fmi3())
        .map(|model| GeneratedFile {
            path: model_description_path(model),
            contents: model_description(model),
        })
        .collect();
    files.push(GeneratedFile {
        path: PathBuf::from(HEADER_PATH),
        contents: header()?,
    });
    Ok(files)
}

/// The one writer of generated files: returns whether it wrote; in check mode a difference
/// is an error instead.
pub fn ensure_file(root: &Path, file: &GeneratedFile, mode: Mode) -> Result<bool, Error> {
    let path = root.join(&file.path);
    let current = match fs::read_to_string(&path) {
        Ok(text) => Some(text),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => return Err(io(&path)(e)),
    };
    if current.as_deref() == Some(file.contents.as_str()) {
        return Ok(false);
    }
    if mode == Mode::Check {
        return Err(Error::Stale {
            path: file.path.clone(),
        });
    }
    if let Some(dir) = path.parent() {
        fs::create_dir_all(dir).map_err(io(dir))?;
    }
    fs::write(&path, &file.contents).map_err(io(&path))?;
    Ok(true)
}

pub fn model_description_path(model: &FmuModel) -> PathBuf {
    model
        .standard
        .description_dir()
        .join(format!("{}.xml", model.identifier))
}

/// `modelDescription.xml` as committed and packaged (the generator writes the notice itself,
/// after the XML declaration, since nothing may precede `<?xml`).
pub fn model_description(model: &FmuModel) -> String {
    (model.model_description)()
}

/// `include/hdd_servo.h`: cbindgen's prototypes of the crate's exports, with the standard's
/// types written out in front of them ([`header::finish`]).
pub fn header() -> Result<String, Error> {
    let config_path = root().join("cbindgen.toml");
    let mut config =
        cbindgen::Config::from_file(&config_path).map_err(|message| Error::HeaderConfig {
            path: relative(&config_path).to_path_buf(),
            message,
        })?;
    config.export.exclude = standard_type_names()?;
    config.after_includes = Some(header::TYPES_MARKER.to_owned());
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_crate(root())
        .generate()
        .map_err(Error::Header)?;
    let mut bytes = Vec::new();
    bindings.write(&mut bytes);
    header::finish(&String::from_utf8_lossy(&bytes))
}

/// Every item `src/fmi/types.rs` defines: the standard's names, which cbindgen must not
/// emit (the header writes the standard's C definitions of them itself, [`mod@header`]).
pub fn standard_type_names() -> Result<Vec<String>, Error> {
    let path = root().join("src/fmi/types.rs");
    let source = fs::read_to_string(&path).map_err(io(&path))?;
    Ok(source
        .lines()
        .filter_map(|line| {
            let rest = ["pub type ", "pub const ", "pub struct ", "pub enum "]
                .iter()
                .find_map(|keyword| line.strip_prefix(keyword))?;
            let end = rest
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .unwrap_or(rest.len());
            Some(rest[..end].to_owned())
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmi2::all_functions;
    use std::collections::BTreeSet;

    /// The first line (in XML the line after the declaration) of every generated file.
    const GENERATED_NOTICE: &str = "generated by `cargo xtask codegen`, do not edit";

    #[test]
    fn generated_files_are_fresh() {
        for file in generated_files().expect("generating") {
            if let Err(e) = ensure_file(root(), &file, Mode::Check) {
                panic!("{e}");
            }
        }
    }

    #[test]
    fn check_mode_reports_a_stale_file_and_leaves_it() {
        let dir = std::env::temp_dir().join(format!("codegen-check-{}", std::process::id()));
        fs::create_dir_all(dir.join("include")).unwrap();
        fs::write(dir.join(HEADER_PATH), "old").unwrap();
        let file = GeneratedFile {
            path: PathBuf::from(HEADER_PATH),
            contents: "new".into(),
        };
        let err = ensure_file(&dir, &file, Mode::Check).unwrap_err();
        assert_eq!(
            err.to_string(),
            "`include/hdd_servo.h` is stale: run `cargo xtask codegen` and commit"
        );
        assert_eq!(fs::read_to_string(dir.join(HEADER_PATH)).unwrap(), "old");
        assert!(ensure_file(&dir, &file, Mode::Write).unwrap());
        assert!(!ensure_file(&dir, &file, Mode::Check).unwrap());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn generated_files_start_with_the_notice() {
        for file in generated_files().unwrap() {
            let mut lines = file.contents.lines();
            let first = lines.next().unwrap_or_default();
            let notice_line = if first.starts_with("<?xml") {
                lines.next().unwrap_or_default()
            } else {
                first
            };
            assert!(
                notice_line.contains(GENERATED_NOTICE),
                "{}: no notice in {notice_line:?}",
                file.path.display()
            );
        }
    }

    #[test]
    fn model_description_keeps_the_declaration_first() {
        let model = models::all()[0];
        let xml = model_description(&model);
        assert!(xml.starts_with("<?xml"), "{}", &xml[..80.min(xml.len())]);
        assert_eq!(xml.matches(GENERATED_NOTICE).count(), 1);
        assert!(xml.contains(&format!("guid=\"{}\"", (model.guid)())));
    }

    #[test]
    fn standard_names_cover_the_types_the_exports_use() {
        let names = standard_type_names().unwrap();
        for expected in [
            "fmi2Status",
            "fmi2Component",
            "fmi2CallbackFunctions",
            "fmi2OK",
        ] {
            assert!(
                names.iter().any(|n| n == expected),
                "{expected} in {names:?}"
            );
        }
    }

    #[test]
    fn header_declares_exactly_the_44_fmi2_and_75_fmi3_functions() {
        let header = header().unwrap();
        let declared: Vec<String> = header::prototypes(&header)
            .into_iter()
            .map(|p| p.name)
            .collect();
        let expected: BTreeSet<&str> = all_functions().chain(crate::fmi3::ALL_FUNCTIONS).collect();
        let found: BTreeSet<&str> = declared.iter().map(String::as_str).collect();
        assert_eq!(declared.len(), 44 + 75, "{declared:?}");
        assert_eq!(found, expected);
        // Self-contained: the only headers it includes are the C library's.
        let includes: Vec<&str> = header
            .lines()
            .filter(|l| l.trim_start().starts_with("#include"))
            .collect();
        assert_eq!(
            includes,
            [
                "#include <stddef.h>",
                "#include <stdbool.h>",
                "#include <stdint.h>"
            ]
        );
    }

    #[test]
    fn header_comments_read_as_c_documentation() {
        let header = header().unwrap();
        for (n, line) in header.lines().enumerate() {
            let comment = line.trim_start();
            if comment.starts_with('*') || comment.starts_with("/*") {
                assert!(
                    !comment.contains("::") && !comment.contains("[`") && !comment.contains("# "),
                    "line {}: {line}",
                    n + 1
                );
            }
        }
        assert_eq!(
            header.matches("@pre ").count(),
            header::prototypes(&header).len() - 3,
            "every function but the three version queries states its precondition"
        );
    }
}
