//! SUNDIALS CVODE (BDF, Newton, dense direct solver) on the plant ODE, through a small
//! hand-written FFI over the few CVODE 6.x functions it needs.
//!
//! The library is `dlopen`ed at run time (`libsundials_cvode.so.6`, Debian's
//! `libsundials-dev`), so nothing links against it: where it is not installed the bench
//! says so and skips CVODE. The Jacobian is CVODE's own difference quotient (the analytic
//! one is private to the plant module). As an FMU wrapping CVODE must, every communication
//! point re-initialises the integrator (`CVodeReInit`), because `u` jumps there.

use crate::solvers::{rhs, Problem};
use hdd_servo_fmu::plant::{default_tolerances, PlantParams};
use libloading::Library;
use std::ffi::{c_int, c_long, c_void};
use std::fmt;

type NVector = *mut c_void;
type SunContext = *mut c_void;
/// `sunindextype` of Debian's build (`SUNDIALS_INT64_T`).
type SunIndex = i64;
type RhsFn = unsafe extern "C" fn(f64, NVector, NVector, *mut c_void) -> c_int;

const CV_BDF: c_int = 2;
const CV_NORMAL: c_int = 1;

/// The names the library is looked for under.
const LIBRARY_NAMES: [&str; 2] = ["libsundials_cvode.so.6", "libsundials_cvode.so"];

/// Why CVODE could not run.
#[derive(Debug)]
pub enum CvodeError {
    /// Not installed (or not version 6): the bench skips CVODE.
    NotInstalled(String),
    Call {
        function: &'static str,
        flag: c_int,
    },
}

impl fmt::Display for CvodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotInstalled(why) => write!(
                f,
                "SUNDIALS CVODE 6 not found ({why}); install Debian's libsundials-dev to compare"
            ),
            Self::Call { function, flag } => write!(f, "{function} returned {flag}"),
        }
    }
}

impl std::error::Error for CvodeError {}

struct Api {
    context_create: unsafe extern "C" fn(*mut c_void, *mut SunContext) -> c_int,
    context_free: unsafe extern "C" fn(*mut SunContext) -> c_int,
    new_serial: unsafe extern "C" fn(SunIndex, SunContext) -> NVector,
    array: unsafe extern "C" fn(NVector) -> *mut f64,
    destroy: unsafe extern "C" fn(NVector),
    dense_matrix: unsafe extern "C" fn(SunIndex, SunIndex, SunContext) -> *mut c_void,
    matrix_destroy: unsafe extern "C" fn(*mut c_void),
    dense_solver: unsafe extern "C" fn(NVector, *mut c_void, SunContext) -> *mut c_void,
    solver_free: unsafe extern "C" fn(*mut c_void) -> c_int,
    create: unsafe extern "C" fn(c_int, SunContext) -> *mut c_void,
    init: unsafe extern "C" fn(*mut c_void, RhsFn, f64, NVector) -> c_int,
    reinit: unsafe extern "C" fn(*mut c_void, f64, NVector) -> c_int,
    tolerances: unsafe extern "C" fn(*mut c_void, f64, NVector) -> c_int,
    set_linear_solver: unsafe extern "C" fn(*mut c_void, *mut c_void, *mut c_void) -> c_int,
    set_user_data: unsafe extern "C" fn(*mut c_void, *mut c_void) -> c_int,
    set_stop_time: unsafe extern "C" fn(*mut c_void, f64) -> c_int,
    set_max_steps: unsafe extern "C" fn(*mut c_void, c_long) -> c_int,
    solve: unsafe extern "C" fn(*mut c_void, f64, NVector, *mut f64, c_int) -> c_int,
    num_steps: unsafe extern "C" fn(*mut c_void, *mut c_long) -> c_int,
    free: unsafe extern "C" fn(*mut *mut c_void),
}

/// The loaded library.
pub struct Cvode {
    api: Api,
    _library: Library,
}

/// What the right-hand side callback reaches through CVODE's `user_data`.
struct UserData {
    params: PlantParams,
    u: f64,
    array: unsafe extern "C" fn(NVector) -> *mut f64,
}

/// CVODE's `CVRhsFn`: `ydot = f(t, y)` with the held `u`.
unsafe extern "C" fn plant_rhs(t: f64, y: NVector, ydot: NVector, user: *mut c_void) -> c_int {
    // SAFETY: `user` is the `UserData` given to CVodeSetUserData, alive during CVode; `y`
    // and `ydot` are serial vectors of length 3 owned by CVODE for this call.
    unsafe {
        let data = &*user.cast::<UserData>();
        let y = std::slice::from_raw_parts((data.array)(y), 3);
        let ydot = std::slice::from_raw_parts_mut((data.array)(ydot), 3);
        let f = rhs(&data.params, t, [y[0], y[1], y[2]], data.u);
        ydot.copy_from_slice(&f);
    }
    // The right-hand side is plain arithmetic: it cannot fail or unwind.
    0
}

fn check(function: &'static str, flag: c_int) -> Result<(), CvodeError> {
    if flag < 0 {
        Err(CvodeError::Call { function, flag })
    } else {
        Ok(())
    }
}

/// Result of one CVODE run.
pub struct CvodeRun {
    pub final_state: [f64; 3],
    pub internal_steps: u64,
}

impl Cvode {
    /// Loads CVODE, or says why it cannot.
    pub fn load() -> Result<Self, CvodeError> {
        let mut last = String::new();
        for name in LIBRARY_NAMES {
            // SAFETY: loading runs SUNDIALS' initialisers, which only set up its own state.
            match unsafe { Library::new(name) } {
                Ok(library) => return Self::with(library),
                Err(e) => last = e.to_string(),
            }
        }
        Err(CvodeError::NotInstalled(last))
    }

    fn with(library: Library) -> Result<Self, CvodeError> {
        macro_rules! get {
            ($name:literal) => {
                // SAFETY: each field's type is the C prototype of the CVODE 6.x function of
                // that name (cvode.h, nvector_serial.h, sunmatrix_dense.h, sunlinsol_dense.h,
                // sundials_context.h); the pointer is used only while `library` is loaded.
                *unsafe { library.get(concat!($name, "\0").as_bytes()) }
                    .map_err(|e| CvodeError::NotInstalled(e.to_string()))?
            };
        }
        let api = Api {
            context_create: get!("SUNContext_Create"),
            context_free: get!("SUNContext_Free"),
            new_serial: get!("N_VNew_Serial"),
            array: get!("N_VGetArrayPointer"),
            destroy: get!("N_VDestroy"),
            dense_matrix: get!("SUNDenseMatrix"),
            matrix_destroy: get!("SUNMatDestroy"),
            dense_solver: get!("SUNLinSol_Dense"),
            solver_free: get!("SUNLinSolFree"),
            create: get!("CVodeCreate"),
            init: get!("CVodeInit"),
            reinit: get!("CVodeReInit"),
            tolerances: get!("CVodeSVtolerances"),
            set_linear_solver: get!("CVodeSetLinearSolver"),
            set_user_data: get!("CVodeSetUserData"),
            set_stop_time: get!("CVodeSetStopTime"),
            set_max_steps: get!("CVodeSetMaxNumSteps"),
            solve: get!("CVode"),
            num_steps: get!("CVodeGetNumSteps"),
            free: get!("CVodeFree"),
        };
        Ok(Self {
            api,
            _library: library,
        })
    }

    /// Integrates `problem` with the plant's default tolerances scaled by `factor`,
    /// re-initialising at every communication point.
    pub fn run(&self, problem: &Problem<'_>, factor: f64) -> Result<CvodeRun, CvodeError> {
        let a = &self.api;
        let tolerances = default_tolerances().scaled(factor);
        let mut data = UserData {
            params: problem.params,
            u: 0.0,
            array: a.array,
        };
        let mut ctx: SunContext = std::ptr::null_mut();
        // SAFETY: the calls follow CVODE's documented life cycle: context, vectors, solver
        // memory, init, linear solver; every object is freed below in reverse order; the
        // vectors are serial of length 3 and accessed through their data pointer only.
        unsafe {
            check(
                "SUNContext_Create",
                (a.context_create)(std::ptr::null_mut(), &mut ctx),
            )?;
            let y = (a.new_serial)(3, ctx);
            let abstol = (a.new_serial)(3, ctx);
            let matrix = (a.dense_matrix)(3, 3, ctx);
            let solver = (a.dense_solver)(y, matrix, ctx);
            let mut mem = (a.create)(CV_BDF, ctx);
            let result = (|| {
                if y.is_null()
                    || abstol.is_null()
                    || matrix.is_null()
                    || solver.is_null()
                    || mem.is_null()
                {
                    return Err(CvodeError::Call {
                        function: "a SUNDIALS constructor",
                        flag: -1,
                    });
                }
                let yv = std::slice::from_raw_parts_mut((a.array)(y), 3);
                yv.fill(0.0);
                std::slice::from_raw_parts_mut((a.array)(abstol), 3)
                    .copy_from_slice(tolerances.absolute.as_slice());
                check("CVodeInit", (a.init)(mem, plant_rhs, 0.0, y))?;
                check(
                    "CVodeSVtolerances",
                    (a.tolerances)(mem, tolerances.relative, abstol),
                )?;
                check(
                    "CVodeSetLinearSolver",
                    (a.set_linear_solver)(mem, solver, matrix),
                )?;
                check(
                    "CVodeSetUserData",
                    (a.set_user_data)(mem, std::ptr::from_mut(&mut data).cast()),
                )?;
                check("CVodeSetMaxNumSteps", (a.set_max_steps)(mem, 100_000))?;
                let mut internal_steps = 0u64;
                for k in 0..problem.steps {
                    let t = k as f64 * problem.h;
                    let t_next = (k + 1) as f64 * problem.h;
                    data.u = problem.controls.at(t);
                    check("CVodeReInit", (a.reinit)(mem, t, y))?;
                    check("CVodeSetStopTime", (a.set_stop_time)(mem, t_next))?;
                    let mut t_reached = t;
                    check(
                        "CVode",
                        (a.solve)(mem, t_next, y, &mut t_reached, CV_NORMAL),
                    )?;
                    let mut n: c_long = 0;
                    check("CVodeGetNumSteps", (a.num_steps)(mem, &mut n))?;
                    internal_steps += n as u64;
                }
                let yv = std::slice::from_raw_parts((a.array)(y), 3);
                Ok(CvodeRun {
                    final_state: [yv[0], yv[1], yv[2]],
                    internal_steps,
                })
            })();
            if !mem.is_null() {
                (a.free)(&mut mem);
            }
            if !solver.is_null() {
                (a.solver_free)(solver);
            }
            if !matrix.is_null() {
                (a.matrix_destroy)(matrix);
            }
            for v in [y, abstol] {
                if !v.is_null() {
                    (a.destroy)(v);
                }
            }
            (a.context_free)(&mut ctx);
            result
        }
    }
}
