//! What an `fmi2Component` points to, and the guard every call on it runs through.

use crate::fmi::error::FmiError;
use crate::fmi::instance::{Component, Lifecycle};
use crate::fmi::logging::Logger;
use crate::fmi::model::ValueReference;
use crate::fmi::state::{Call, CallKind, Interface, State};
use crate::fmi::types::{fmi2Error, fmi2OK, fmi2Status};
use std::any::Any;
use std::ffi::c_void;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// One instance as the importer holds it: the component behind it (a [`Guarded`] 2.0 one,
/// or a 3.0 one) and the guard of its calls; the C pointer of either version points to one.
pub struct Handle<C: ?Sized> {
    guard: Guard,
    component: Box<C>,
}

/// What an `fmi2Component` points to.
pub type Handle2 = Handle<dyn Guarded>;

/// What every call on an instance checks and reports through, besides the component itself:
/// its logger, its interface and whether a panic has made it unusable.
pub struct Guard {
    logger: Logger,
    /// The component's interface, fixed at instantiation; kept here so that the state check
    /// of every call asks the component one thing, not two.
    interface: Interface,
    poisoned: bool,
}

/// A [`Component`] whose hot calls (`fmi2GetReal`, `fmi2SetReal`, `fmi2DoStep`, a master's
/// every step) run whole in one dynamic call, guard included: compiled for each model, the
/// state check, the call and the mapping of its result are then one function with no
/// dynamic call or `Result` in memory between them. Every other call goes through
/// [`Handle::call`], the same guard around the `dyn Guarded`.
pub trait Guarded: Component {
    fn get_real_guarded(
        &mut self,
        guard: &mut Guard,
        vr: &[ValueReference],
        value: &mut [f64],
    ) -> fmi2Status;
    fn set_real_guarded(
        &mut self,
        guard: &mut Guard,
        vr: &[ValueReference],
        value: &[f64],
    ) -> fmi2Status;
    fn do_step_guarded(&mut self, guard: &mut Guard, t: f64, h: f64) -> fmi2Status;
}

impl<C: Component> Guarded for C {
    fn get_real_guarded(
        &mut self,
        guard: &mut Guard,
        vr: &[ValueReference],
        value: &mut [f64],
    ) -> fmi2Status {
        guard.run(self, Call::GetReal, |component, _| {
            component.get_real(vr, value)
        })
    }

    fn set_real_guarded(
        &mut self,
        guard: &mut Guard,
        vr: &[ValueReference],
        value: &[f64],
    ) -> fmi2Status {
        guard.run(self, Call::SetReal, |component, _| {
            component.set_real(vr, value)
        })
    }

    fn do_step_guarded(&mut self, guard: &mut Guard, t: f64, h: f64) -> fmi2Status {
        guard.run(self, Call::DoStep, |component, _| component.do_step(t, h))
    }
}

impl<C: Lifecycle + ?Sized> Handle<C> {
    pub fn with_guard(guard: Guard, component: Box<C>) -> Box<Self> {
        Box::new(Self { guard, component })
    }

    pub fn into_raw(self: Box<Self>) -> *mut c_void {
        Box::into_raw(self).cast()
    }

    /// # Safety
    /// `c` is NULL or came from `Handle::<C>::into_raw` (the same `C`) and has not been
    /// freed, and no other call uses it for `'a`: the standard forbids concurrent calls on
    /// one instance, and a callback (the logger) calling back into the instance that is
    /// logging is such a call too, which the standard's callbacks have no reason to make.
    pub unsafe fn from_raw<'a>(c: *mut c_void) -> Option<&'a mut Self> {
        // SAFETY: by the contract above, a non-NULL `c` is a live, exclusive `Handle<C>`.
        unsafe { c.cast::<Self>().as_mut() }
    }

    /// Frees the instance, `call` being the version's `FreeInstance` (for the trace).
    ///
    /// # Safety
    /// As for [`Handle::from_raw`]; `c` is not used again afterwards.
    pub unsafe fn free<K: CallKind>(c: *mut c_void, call: K) {
        if c.is_null() {
            return;
        }
        // SAFETY: by the contract above, `c` is the pointer of a leaked `Box<Handle<C>>`.
        let handle = unsafe { Box::from_raw(c.cast::<Self>()) };
        handle.guard.logger.trace(call.name());
        // A panicking drop must not unwind into C; the memory is lost then, nothing else.
        let _ = catch_unwind(AssertUnwindSafe(move || drop(handle)));
    }

    pub fn logger(&self) -> &Logger {
        &self.guard.logger
    }

    /// Runs `body` as `call` on the component, guarded as the hot calls are: refused in a
    /// state the call is not allowed in by the version's table `K` (a poisoned instance is
    /// in [`State::Poisoned`]), traced under `logCalls`, panics caught (and the instance
    /// poisoned until a reset or a restored state), and the outcome logged once and mapped
    /// to its status.
    #[inline(always)]
    pub fn call<K: CallKind>(
        &mut self,
        call: K,
        body: impl FnOnce(&mut C, &mut Logger) -> Result<(), FmiError>,
    ) -> fmi2Status {
        self.guard.run(&mut *self.component, call, body)
    }

    /// [`Handle::call`] out of line: the general path of a hot call, so that its export
    /// stays a few tests and a jump.
    #[cold]
    #[inline(never)]
    pub fn call_cold<K: CallKind>(
        &mut self,
        call: K,
        body: impl FnOnce(&mut C, &mut Logger) -> Result<(), FmiError>,
    ) -> fmi2Status {
        self.call(call, body)
    }
}

impl Handle2 {
    pub fn new(logger: Logger, component: Box<dyn Guarded>) -> Box<Self> {
        let guard = Guard::new(logger, component.interface());
        Self::with_guard(guard, component)
    }

    /// `fmi2GetReal` with its arrays decoded.
    pub fn get_real(&mut self, vr: &[ValueReference], value: &mut [f64]) -> fmi2Status {
        self.component.get_real_guarded(&mut self.guard, vr, value)
    }

    /// `fmi2SetReal` with its arrays decoded.
    pub fn set_real(&mut self, vr: &[ValueReference], value: &[f64]) -> fmi2Status {
        self.component.set_real_guarded(&mut self.guard, vr, value)
    }

    /// `fmi2DoStep`.
    pub fn do_step(&mut self, t: f64, h: f64) -> fmi2Status {
        self.component.do_step_guarded(&mut self.guard, t, h)
    }
}

impl Guard {
    /// The guard of a new instance of `interface`: not poisoned.
    pub fn new(logger: Logger, interface: Interface) -> Self {
        Self {
            logger,
            interface,
            poisoned: false,
        }
    }

    pub fn logger(&self) -> &Logger {
        &self.logger
    }

    /// Runs `body` as `call` on `component`: refused in a state the call is not allowed in
    /// (a poisoned instance is in [`State::Poisoned`]), traced under `logCalls`, panics
    /// caught (and the instance poisoned until a reset or a restored state), and the outcome
    /// logged once and mapped to its status.
    ///
    /// Everything but the success path is out of line (`Guard::refuse`,
    /// `Guard::panicked`, [`Logger::report`]): inlined into each call, the guard is a few
    /// tests around the body.
    ///
    /// The same for both versions of the standard: `K` is the version's [`CallKind`], whose
    /// state table decides, and whose `ERROR_STATE` an `fmiError` moves the instance to.
    #[inline(always)]
    pub fn run<C: Lifecycle + ?Sized, K: CallKind>(
        &mut self,
        component: &mut C,
        call: K,
        body: impl FnOnce(&mut C, &mut Logger) -> Result<(), FmiError>,
    ) -> fmi2Status {
        self.logger.trace(call.name());
        let state = if self.poisoned {
            State::Poisoned
        } else {
            component.state()
        };
        if !call.allowed(self.interface, state) {
            return self.refuse(component, call, state);
        }
        let logger = &mut self.logger;
        match catch_unwind(AssertUnwindSafe(|| body(component, logger))) {
            Ok(Ok(())) => {
                // Both replace the instance data as a whole: nothing half-updated is left.
                if call.replaces_data() {
                    self.poisoned = false;
                }
                fmi2OK
            }
            Ok(Err(error)) => self.failed(component, call, &error),
            Err(payload) => self.panicked(call, payload),
        }
    }

    #[cold]
    #[inline(never)]
    fn refuse<C: Lifecycle + ?Sized, K: CallKind>(
        &self,
        component: &mut C,
        call: K,
        state: State,
    ) -> fmi2Status {
        self.failed(component, call, &FmiError::IllegalCallSequence { state })
    }

    /// Logs `error` once; an `fmiError` moves the instance to the version's error state.
    #[cold]
    #[inline(never)]
    fn failed<C: Lifecycle + ?Sized, K: CallKind>(
        &self,
        component: &mut C,
        call: K,
        error: &FmiError,
    ) -> fmi2Status {
        let status = self.logger.report(call.name(), error);
        if let Some(state) = K::ERROR_STATE {
            if status == fmi2Error && !self.poisoned {
                component.force_state(state);
            }
        }
        status
    }

    #[cold]
    #[inline(never)]
    fn panicked<K: CallKind>(&mut self, call: K, payload: Box<dyn Any + Send>) -> fmi2Status {
        self.poisoned = true;
        let message = panic_message(payload.as_ref());
        self.logger
            .report(call.name(), &FmiError::Panic { message })
    }
}

/// The text of a panic payload (`panic!` makes a `&str` or a `String`).
pub fn panic_message(payload: &(dyn Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown payload".to_owned()
    }
}
