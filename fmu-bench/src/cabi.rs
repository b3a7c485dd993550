//! The FMUs through their C ABI: the packaged binary `dlopen`ed and called as an importer does.
//!
//! Lean on purpose: a benchmark of the FMU must not measure an importer's bookkeeping, so a
//! call is the function pointer and one status check. The function types are taken from the
//! library's own exports (`as unsafe extern "C" fn(..)`), so they cannot drift from them.

use hdd_servo_fmu::fmi::exports;
use hdd_servo_fmu::fmi::model::{guid, Model};
use hdd_servo_fmu::fmi::types::{
    fmi2CallbackFunctions, fmi2CoSimulation, fmi2Component, fmi2False, fmi2OK, fmi2Status,
    fmi2True, fmi2ValueReference,
};
use libloading::Library;
use std::ffi::CString;
use std::fmt;
use std::path::{Path, PathBuf};
use std::ptr;

/// Why loading or a call failed.
#[derive(Debug)]
pub enum AbiError {
    Load {
        path: PathBuf,
        source: libloading::Error,
    },
    Instantiate {
        model: &'static str,
    },
    Call {
        function: &'static str,
        status: fmi2Status,
    },
    UnknownVariable {
        model: &'static str,
        name: &'static str,
    },
}

impl fmt::Display for AbiError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Load { path, source } => write!(f, "cannot load {}: {source}", path.display()),
            Self::Instantiate { model } => write!(f, "fmi2Instantiate of {model} returned NULL"),
            Self::Call { function, status } => write!(f, "{function} returned status {status}"),
            Self::UnknownVariable { model, name } => write!(f, "{model} has no variable `{name}`"),
        }
    }
}

impl std::error::Error for AbiError {}

/// The value reference of `name` in `M`'s variable table (the table the XML is made from).
pub fn vr<M: Model>(name: &'static str) -> Result<fmi2ValueReference, AbiError> {
    M::variables()
        .iter()
        .find(|v| v.name == name)
        .map(|v| v.value_reference)
        .ok_or(AbiError::UnknownVariable {
            model: M::MODEL_IDENTIFIER,
            name,
        })
}

/// Where the binary of `model` is: `$HDD_BENCH_FMU_DIR/<model>/binaries/linux64/<model>.so`
/// (the unpacked FMUs `cargo xtask bench` prepares), else the release cdylib itself.
pub fn binary_of(model: &str) -> PathBuf {
    match std::env::var_os("HDD_BENCH_FMU_DIR") {
        Some(dir) => Path::new(&dir)
            .join(model)
            .join("binaries/linux64")
            .join(format!("{model}.so")),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/release/libhdd_servo_fmu.so"),
    }
}

/// The exported functions a co-simulation master calls, copied out of the library.
struct Api {
    instantiate: unsafe extern "C" fn(
        *const std::ffi::c_char,
        i32,
        *const std::ffi::c_char,
        *const std::ffi::c_char,
        *const fmi2CallbackFunctions,
        i32,
        i32,
    ) -> fmi2Component,
    free_instance: unsafe extern "C" fn(fmi2Component),
    setup_experiment: unsafe extern "C" fn(fmi2Component, i32, f64, f64, i32, f64) -> fmi2Status,
    enter_initialization_mode: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    exit_initialization_mode: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    reset: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    get_real: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut f64,
    ) -> fmi2Status,
    set_real: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const f64,
    ) -> fmi2Status,
    set_integer: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const i32,
    ) -> fmi2Status,
    do_step: unsafe extern "C" fn(fmi2Component, f64, f64, i32) -> fmi2Status,
}

/// Looks `name` up with the type of `like`, the library's own export of that name.
///
/// # Safety
/// `like` must be the export called `name`, so the symbol has its type.
unsafe fn symbol<F: Copy>(
    library: &Library,
    path: &Path,
    name: &str,
    _like: F,
) -> Result<F, AbiError> {
    // SAFETY: the type is that of the same-named export (caller's guarantee); the pointer
    // is used only while `library` is loaded (`Fmu` keeps them together).
    unsafe { library.get::<F>(name.as_bytes()) }
        .map(|s| *s)
        .map_err(|source| AbiError::Load {
            path: path.to_owned(),
            source,
        })
}

/// One loaded FMU binary.
pub struct Fmu {
    api: Api,
    _library: Library,
}

impl Fmu {
    /// Loads the binary of model `M` (see [`binary_of`]).
    pub fn load<M: Model>() -> Result<Self, AbiError> {
        let path = binary_of(M::MODEL_IDENTIFIER);
        // SAFETY: loading runs the library's initialisers, of which ours has none beyond std.
        let library = unsafe { Library::new(&path) }.map_err(|source| AbiError::Load {
            path: path.clone(),
            source,
        })?;
        let p = path.as_path();
        // SAFETY (each lookup): `like` is the export of the same name.
        let api = unsafe {
            Api {
                instantiate: symbol(
                    &library,
                    p,
                    "fmi2Instantiate",
                    exports::fmi2Instantiate as _,
                )?,
                free_instance: symbol(
                    &library,
                    p,
                    "fmi2FreeInstance",
                    exports::fmi2FreeInstance as _,
                )?,
                setup_experiment: symbol(
                    &library,
                    p,
                    "fmi2SetupExperiment",
                    exports::fmi2SetupExperiment as _,
                )?,
                enter_initialization_mode: symbol(
                    &library,
                    p,
                    "fmi2EnterInitializationMode",
                    exports::fmi2EnterInitializationMode as _,
                )?,
                exit_initialization_mode: symbol(
                    &library,
                    p,
                    "fmi2ExitInitializationMode",
                    exports::fmi2ExitInitializationMode as _,
                )?,
                reset: symbol(&library, p, "fmi2Reset", exports::fmi2Reset as _)?,
                get_real: symbol(&library, p, "fmi2GetReal", exports::fmi2GetReal as _)?,
                set_real: symbol(&library, p, "fmi2SetReal", exports::fmi2SetReal as _)?,
                set_integer: symbol(&library, p, "fmi2SetInteger", exports::fmi2SetInteger as _)?,
                do_step: symbol(&library, p, "fmi2DoStep", exports::fmi2DoStep as _)?,
            }
        };
        Ok(Self {
            api,
            _library: library,
        })
    }

    /// An instance of `M` (co-simulation, no logger: the benches make no failing call).
    pub fn instantiate<M: Model>(&self) -> Result<Instance<'_>, AbiError> {
        let name = CString::new(M::MODEL_IDENTIFIER).expect("identifiers have no NUL");
        let guid = CString::new(guid::<M>()).expect("GUIDs have no NUL");
        let callbacks = fmi2CallbackFunctions {
            logger: None,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: ptr::null_mut(),
        };
        // SAFETY: NUL-terminated strings and callbacks valid for the call (the FMU copies them).
        let c = unsafe {
            (self.api.instantiate)(
                name.as_ptr(),
                fmi2CoSimulation,
                guid.as_ptr(),
                ptr::null(),
                &callbacks,
                fmi2False,
                fmi2False,
            )
        };
        if c.is_null() {
            return Err(AbiError::Instantiate {
                model: M::MODEL_IDENTIFIER,
            });
        }
        Ok(Instance { fmu: self, c })
    }
}

/// A live instance; freed on drop.
pub struct Instance<'a> {
    fmu: &'a Fmu,
    c: fmi2Component,
}

fn ok(function: &'static str, status: fmi2Status) -> Result<(), AbiError> {
    if status == fmi2OK {
        Ok(())
    } else {
        Err(AbiError::Call { function, status })
    }
}

impl Instance<'_> {
    /// Setup, enter and exit initialization at `start` (no stop time).
    pub fn initialize(&mut self, start: f64) -> Result<(), AbiError> {
        // SAFETY (all three): a live instance used only through `&mut self`.
        unsafe {
            ok(
                "fmi2SetupExperiment",
                (self.fmu.api.setup_experiment)(self.c, fmi2False, 0.0, start, fmi2False, 0.0),
            )?;
            ok(
                "fmi2EnterInitializationMode",
                (self.fmu.api.enter_initialization_mode)(self.c),
            )?;
            ok(
                "fmi2ExitInitializationMode",
                (self.fmu.api.exit_initialization_mode)(self.c),
            )
        }
    }

    /// `fmi2Reset` then [`Self::initialize`]: back to the start values.
    pub fn restart(&mut self, start: f64) -> Result<(), AbiError> {
        // SAFETY: a live instance used only through `&mut self`.
        ok("fmi2Reset", unsafe { (self.fmu.api.reset)(self.c) })?;
        self.initialize(start)
    }

    #[inline]
    pub fn set_reals<const N: usize>(
        &mut self,
        vr: &[fmi2ValueReference; N],
        value: &[f64; N],
    ) -> Result<(), AbiError> {
        // SAFETY: both arrays hold N elements; a live instance.
        ok("fmi2SetReal", unsafe {
            (self.fmu.api.set_real)(self.c, vr.as_ptr(), N, value.as_ptr())
        })
    }

    #[inline]
    pub fn get_reals<const N: usize>(
        &mut self,
        vr: &[fmi2ValueReference; N],
    ) -> Result<[f64; N], AbiError> {
        let mut value = [0.0; N];
        // SAFETY: both arrays hold N elements; a live instance.
        ok("fmi2GetReal", unsafe {
            (self.fmu.api.get_real)(self.c, vr.as_ptr(), N, value.as_mut_ptr())
        })?;
        Ok(value)
    }

    pub fn set_integer(&mut self, vr: fmi2ValueReference, value: i32) -> Result<(), AbiError> {
        // SAFETY: one-element arrays; a live instance.
        ok("fmi2SetInteger", unsafe {
            (self.fmu.api.set_integer)(self.c, &vr, 1, &value)
        })
    }

    #[inline]
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), AbiError> {
        // SAFETY: a live instance.
        ok("fmi2DoStep", unsafe {
            (self.fmu.api.do_step)(self.c, t, h, fmi2True)
        })
    }
}

impl Drop for Instance<'_> {
    fn drop(&mut self) {
        // SAFETY: the instance is live and never used again.
        unsafe { (self.fmu.api.free_instance)(self.c) }
    }
}
