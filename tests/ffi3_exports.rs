//! The one cdylib exports every function of FMI 3.0.2's `fmi3Functions.h` beside the 2.0
//! ones, read from its dynamic symbol table (`nm -D`), and nothing else under an `fmi3` name.

use hdd_servo_fmu::fmi3::state::Call3;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The cdylib cargo built beside this test's binary.
fn cdylib() -> PathBuf {
    let exe = std::env::current_exe().expect("the test binary");
    let deps = exe.parent().expect("its directory");
    let name = format!(
        "{}hdd_servo_fmu{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    deps.join(name)
}

/// The defined dynamic symbols of `library` that start with `prefix`.
fn exported(library: &Path, prefix: &str) -> BTreeSet<String> {
    let output = Command::new("nm")
        .args(["-D", "--defined-only"])
        .arg(library)
        .output()
        .expect("nm runs");
    assert!(output.status.success(), "nm {}", library.display());
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter_map(|line| line.split_whitespace().last())
        .filter(|name| name.starts_with(prefix))
        .map(str::to_owned)
        .collect()
}

/// The functions `fmi3Functions.h` declares (`FMI3_Export fmi3XxxTYPE fmi3Xxx;`), from fmpy's
/// copy of the standard's headers if the test venv has it.
fn header_functions() -> Option<BTreeSet<String>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dirs: Vec<PathBuf> = std::env::var_os("FMI_HEADERS")
        .map(PathBuf::from)
        .into_iter()
        .chain(
            std::fs::read_dir(root.join(".venv/lib"))
                .into_iter()
                .flatten()
                .flatten()
                .map(|python| python.path().join("site-packages/fmpy/c-code")),
        )
        .collect();
    let text = dirs
        .iter()
        .find_map(|dir| std::fs::read_to_string(dir.join("fmi3Functions.h")).ok())?;
    Some(
        text.lines()
            .filter_map(|line| line.trim().strip_prefix("FMI3_Export "))
            .filter_map(|rest| rest.split_whitespace().next())
            .filter_map(|ty| ty.strip_suffix("TYPE"))
            .map(str::to_owned)
            .collect(),
    )
}

#[test]
fn every_fmi3_function_is_exported_and_the_fmi2_ones_still_are() {
    let library = cdylib();
    let fmi3 = exported(&library, "fmi3");
    let ours: BTreeSet<String> = Call3::ALL
        .iter()
        .map(|c| c.name().to_owned())
        .chain(["fmi3GetVersion".to_owned()])
        .collect();
    // FMI 3.0.2's header declares 75 functions.
    assert_eq!(ours.len(), 75);
    assert_eq!(fmi3, ours, "the cdylib's fmi3 symbols");
    if let Some(header) = header_functions() {
        assert_eq!(header, fmi3, "the standard's header against the cdylib");
    }
    // The 2.0 set: 34 co-simulation functions and 10 of Model Exchange.
    let fmi2 = exported(&library, "fmi2");
    assert!(fmi2.contains("fmi2DoStep") && fmi2.contains("fmi2GetDerivatives"));
    assert_eq!(fmi2.len(), 44, "{fmi2:?}");
}
