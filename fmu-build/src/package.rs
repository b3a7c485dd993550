//! `cargo xtask package-fmu [--platform NAME]...`: builds the cdylib for every platform (or
//! those named), checks each binary is portable, and zips one `target/fmu/<id>.fmu` per model
//! with all of them and their licence texts.

use crate::codegen::model_description;
use crate::error::{io, Error};
use crate::fmi2::all_functions;
use crate::models::{self, FmuModel, Standard};
use crate::toolchain::{Built, Platform};
use crate::workspace::{relative, target_dir};
use crate::{licenses, portable, toolchain};
use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, DateTime, ZipWriter};

/// The FMI platform folder of the Linux x86-64 binary, which the C and memory tests load.
pub const PLATFORM: &str = "linux64";

/// One written archive.
pub struct PackagedFmu {
    pub identifier: &'static str,
    pub path: PathBuf,
    pub size: u64,
}

/// One binary as it goes into every FMU: `binaries/<folder>/<id>.<extension>`.
pub struct Binary {
    pub folder: &'static str,
    pub extension: &'static str,
    pub bytes: Vec<u8>,
}

/// [`package_platforms`] for every platform: what the README's main command packages.
pub fn package_fmus() -> Result<Vec<PackagedFmu>, Error> {
    package_platforms(&Platform::ALL)
}

/// Builds the portable cdylib for `platforms` (installing the toolchain and the Rust targets on
/// first use), refuses any binary that would not load on its platform's baseline with only the
/// system's libraries, and writes every FMU and the SSP into `target/fmu/`, and the FMI 3.0
/// FMUs (the same binaries under the 3.0 platform folders) and their SSP into `target/fmu/fmi3/`.
pub fn package_platforms(platforms: &[Platform]) -> Result<Vec<PackagedFmu>, Error> {
    let started = std::time::Instant::now();
    let toolchain = toolchain::ensure()?;
    let built = toolchain.build(platforms)?;
    let build_seconds = started.elapsed().as_secs_f64();
    let fmi2_exports: Vec<&str> = all_functions().collect();
    // One binary serves both versions, so each of its copies exports both sets.
    let exports: Vec<&str> = fmi2_exports
        .iter()
        .copied()
        .chain(crate::fmi3::ALL_FUNCTIONS)
        .collect();
    let binaries = checked(built, &exports)?;
    let fmi3_binaries = checked(toolchain::fmi3_binaries(platforms)?, &exports)?;
    let licenses = licenses::bundle(&toolchain, platforms)?;
    let out_dir = fmu_dir();
    let mut written = write_models(&out_dir, &models::all(), &binaries, &licenses)?;
    written.extend(write_models(
        &fmi3_dir(),
        &models::fmi3(),
        &fmi3_binaries,
        &licenses,
    )?);
    crate::ssp::write_ssp(&out_dir)?;
    crate::ssp::write_fmi3_ssp(&fmi3_dir())?;
    // The cold time of a first `package-fmu` is what the README states per platform set.
    println!(
        "package-fmu: {} platform(s) built in {build_seconds:.1} s, {} FMUs and 3 SSPs written, {:.1} s in all",
        platforms.len(),
        written.len(),
        started.elapsed().as_secs_f64()
    );
    Ok(written)
}

/// Reads each built binary and refuses it unless it is portable and exports `exports`.
fn checked(built: Vec<Built>, exports: &[&str]) -> Result<Vec<Binary>, Error> {
    let mut binaries = Vec::new();
    for Built {
        platform,
        folder,
        extension,
        path,
    } in built
    {
        let bytes = fs::read(&path).map_err(io(&path))?;
        let description = portable::check_binary(platform, folder, &bytes, exports)?;
        println!(
            "binaries/{folder}/ ({} bytes) from {}: {description}",
            bytes.len(),
            relative(&path).display()
        );
        binaries.push(Binary {
            folder,
            extension,
            bytes,
        });
    }
    Ok(binaries)
}

/// Writes one `<id>.fmu` per model into `out_dir`.
fn write_models(
    out_dir: &Path,
    models: &[FmuModel],
    binaries: &[Binary],
    licenses: &[(String, String)],
) -> Result<Vec<PackagedFmu>, Error> {
    fs::create_dir_all(out_dir).map_err(io(out_dir))?;
    let mut written = Vec::new();
    for model in models {
        let path = out_dir.join(format!("{}.fmu", model.identifier));
        write_fmu(&path, model, binaries, licenses)?;
        let size = fs::metadata(&path).map_err(io(&path))?.len();
        let fmu = PackagedFmu {
            identifier: model.identifier,
            path,
            size,
        };
        let identity = match model.standard {
            Standard::Fmi2 => "guid",
            Standard::Fmi3 => "instantiationToken",
        };
        println!(
            "{}: wrote {} ({} bytes, {identity} {})",
            fmu.identifier,
            relative(&fmu.path).display(),
            fmu.size,
            (model.guid)()
        );
        written.push(fmu);
    }
    Ok(written)
}

/// Where the archives go.
pub fn fmu_dir() -> PathBuf {
    target_dir().join("fmu")
}

/// Where the FMI 3.0 archives go: `fmi3/` inside [`fmu_dir`], so the 2.0 ones keep their names.
pub fn fmi3_dir() -> PathBuf {
    fmu_dir().join("fmi3")
}

/// The archive's entries (forward slashes, as zip and FMI require) and their contents.
fn entries(
    model: &FmuModel,
    binaries: &[Binary],
    licenses: &[(String, String)],
) -> Vec<(String, Vec<u8>, u32)> {
    let mut entries = vec![(
        "modelDescription.xml".into(),
        model_description(model).into_bytes(),
        0o644,
    )];
    entries.extend(binaries.iter().map(|binary| {
        (
            format!(
                "binaries/{}/{}.{}",
                binary.folder, model.identifier, binary.extension
            ),
            binary.bytes.clone(),
            0o755,
        )
    }));
    entries.push((
        "documentation/index.html".into(),
        (model.documentation)().into_bytes(),
        0o644,
    ));
    entries.extend(
        licenses
            .iter()
            .map(|(name, text)| (name.clone(), text.clone().into_bytes(), 0o644)),
    );
    entries
}

/// Writes the archive next to `path` first, so a failure never leaves a truncated FMU.
fn write_fmu(
    path: &Path,
    model: &FmuModel,
    binaries: &[Binary],
    licenses: &[(String, String)],
) -> Result<(), Error> {
    let partial = path.with_extension("fmu.partial");
    let zip_error = |source| Error::Zip {
        path: partial.clone(),
        source,
    };
    let file = File::create(&partial).map_err(io(&partial))?;
    let mut zip = ZipWriter::new(file);
    for (name, contents, mode) in entries(model, binaries, licenses) {
        // A fixed timestamp keeps the archive a function of its contents.
        let options = SimpleFileOptions::default()
            .compression_method(CompressionMethod::Deflated)
            .last_modified_time(DateTime::default())
            .unix_permissions(mode);
        zip.start_file(name, options).map_err(zip_error)?;
        zip.write_all(&contents).map_err(io(&partial))?;
    }
    zip.finish().map_err(zip_error)?;
    fs::rename(&partial, path).map_err(io(path))
}

/// Extracts `fmu` into a fresh `dest` directory.
pub fn unpack(fmu: &Path, dest: &Path) -> Result<(), Error> {
    hdd_fmi_master::unpack(fmu, dest).map_err(Error::Unpack)
}

#[cfg(test)]
pub mod tests {
    use super::*;
    use std::io::Read;
    use std::sync::OnceLock;
    use zip::ZipArchive;

    /// `target/fmu/`, packaged once per test process (the archives are written there atomically).
    pub fn packaged() -> &'static Path {
        static PACKAGED: OnceLock<PathBuf> = OnceLock::new();
        PACKAGED.get_or_init(|| {
            package_fmus().expect("the FMUs package");
            fmu_dir()
        })
    }

    fn read_entry(archive: &mut ZipArchive<File>, name: &str) -> Vec<u8> {
        let mut entry = archive
            .by_name(name)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut bytes = Vec::new();
        entry.read_to_end(&mut bytes).unwrap();
        bytes
    }

    /// `(platform, folder, extension)` of every binary an FMU carries.
    const BINARIES: [(Platform, &str, &str); 5] = [
        (Platform::X86_64Linux, "linux64", "so"),
        (Platform::X86_64Windows, "win64", "dll"),
        (Platform::Aarch64Linux, "aarch64-linux", "so"),
        (Platform::Darwin, "darwin64", "dylib"),
        (Platform::Darwin, "aarch64-darwin", "dylib"),
    ];

    #[test]
    fn packaged_binaries_load_on_their_platforms_and_every_linked_crate_has_its_licence() {
        let dir = packaged();
        let linked = licenses::linked_folders().unwrap();
        assert!(linked.len() > 20, "{linked:?}");
        let exports: Vec<&str> = all_functions().collect();
        assert_eq!(exports.len(), 44);
        for model in models::all() {
            let path = dir.join(format!("{}.fmu", model.identifier));
            let mut archive = ZipArchive::new(File::open(&path).unwrap()).unwrap();
            let so = format!("binaries/{PLATFORM}/{}.so", model.identifier);
            let binary = read_entry(&mut archive, &so);
            let summary = portable::check(&binary, &exports)
                .unwrap_or_else(|e| panic!("{}: {e}", model.identifier));
            assert!(summary.newest_glibc() <= Some(portable::GLIBC_BASELINE));
            assert!(summary.needed.iter().any(|l| l == "libc.so.6"));
            for (platform, folder, extension) in BINARIES {
                let name = format!("binaries/{folder}/{}.{extension}", model.identifier);
                let binary = read_entry(&mut archive, &name);
                portable::check_binary(platform, folder, &binary, &exports)
                    .unwrap_or_else(|e| panic!("{name}: {e}"));
            }
            let binaries = archive
                .file_names()
                .filter(|n| n.starts_with("binaries/"))
                .count();
            assert_eq!(binaries, BINARIES.len(), "{}", model.identifier);

            let names: Vec<String> = archive.file_names().map(str::to_owned).collect();
            for folder in &linked {
                let prefix = format!("{}/{folder}/", licenses::LICENSES_DIR);
                let texts: Vec<&String> = names.iter().filter(|n| n.starts_with(&prefix)).collect();
                assert!(
                    !texts.is_empty(),
                    "{}: no licence text of {folder}",
                    model.identifier
                );
                for name in texts {
                    let text = read_entry(&mut archive, name);
                    assert!(!text.trim_ascii().is_empty(), "{name} is empty");
                }
            }
        }
    }

    /// `(platform, folder, extension)` of every binary an FMI 3.0 FMU carries (§2.5.1.4).
    const FMI3_BINARIES: [(Platform, &str, &str); 5] = [
        (Platform::X86_64Linux, "x86_64-linux", "so"),
        (Platform::X86_64Windows, "x86_64-windows", "dll"),
        (Platform::Aarch64Linux, "aarch64-linux", "so"),
        (Platform::Darwin, "x86_64-darwin", "dylib"),
        (Platform::Darwin, "aarch64-darwin", "dylib"),
    ];

    #[test]
    fn fmi3_fmus_carry_the_same_binaries_under_the_fmi3_folders() {
        packaged();
        let exports: Vec<&str> = all_functions().chain(crate::fmi3::ALL_FUNCTIONS).collect();
        let linux64 = |id: &str| {
            let path = fmu_dir().join(format!("{id}.fmu"));
            let mut archive = ZipArchive::new(File::open(path).unwrap()).unwrap();
            read_entry(&mut archive, &format!("binaries/{PLATFORM}/{id}.so"))
        };
        let fmi2_binary = linux64(models::all()[0].identifier);
        let fmi3_models = models::fmi3();
        assert_eq!(fmi3_models.len(), 6);
        for model in fmi3_models {
            let path = fmi3_dir().join(format!("{}.fmu", model.identifier));
            let mut archive = ZipArchive::new(File::open(&path).unwrap()).unwrap();
            for (platform, folder, extension) in FMI3_BINARIES {
                let name = format!("binaries/{folder}/{}.{extension}", model.identifier);
                let binary = read_entry(&mut archive, &name);
                portable::check_binary(platform, folder, &binary, &exports)
                    .unwrap_or_else(|e| panic!("{name}: {e}"));
                if folder == "x86_64-linux" {
                    assert_eq!(binary, fmi2_binary, "{name}: the 2.0 FMUs' binary");
                }
            }
            let binaries = archive
                .file_names()
                .filter(|n| n.starts_with("binaries/"))
                .count();
            assert_eq!(binaries, FMI3_BINARIES.len(), "{}", model.identifier);
            assert_eq!(
                read_entry(&mut archive, "modelDescription.xml"),
                (model.model_description)().into_bytes()
            );
            assert!(archive
                .file_names()
                .any(|n| n.starts_with(licenses::LICENSES_DIR)));
        }
    }

    #[test]
    fn archive_holds_the_description_binary_and_documentation() {
        let dir = std::env::temp_dir().join(format!("package-test-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let model = models::all()[1];
        let path = dir.join("test.fmu");
        let binary = b"\x7fELF not really".to_vec();
        let binaries = [Binary {
            folder: PLATFORM,
            extension: "so",
            bytes: binary.clone(),
        }];
        let licenses = [(
            "documentation/licenses/README.txt".to_owned(),
            "index".to_owned(),
        )];
        write_fmu(&path, &model, &binaries, &licenses).unwrap();

        let mut archive = ZipArchive::new(File::open(&path).unwrap()).unwrap();
        let mut names: Vec<String> = archive.file_names().map(str::to_owned).collect();
        names.sort();
        let so = format!("binaries/linux64/{}.so", model.identifier);
        assert_eq!(
            names,
            [
                "binaries/linux64/HddAdaptiveController.so",
                "documentation/index.html",
                "documentation/licenses/README.txt",
                "modelDescription.xml"
            ]
        );
        let mut read = |name: &str| {
            let mut entry = archive.by_name(name).unwrap();
            assert_eq!(entry.compression(), CompressionMethod::Deflated);
            let mut bytes = Vec::new();
            entry.read_to_end(&mut bytes).unwrap();
            bytes
        };
        assert_eq!(read(&so), binary);
        let committed = fs::read(
            crate::workspace::root().join(format!("modelDescription/{}.xml", model.identifier)),
        )
        .unwrap();
        assert_eq!(read("modelDescription.xml"), committed);

        let unpacked = dir.join("unpacked");
        unpack(&path, &unpacked).unwrap();
        assert_eq!(fs::read(unpacked.join(&so)).unwrap(), binary);
        assert!(unpacked.join("documentation/index.html").is_file());
        fs::remove_dir_all(&dir).unwrap();
    }
}
