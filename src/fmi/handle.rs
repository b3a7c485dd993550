//! What an `fmi2Component` points to, and the guard every call on it runs through.

use crate::fmi::error::FmiError;
use crate::fmi::instance::Component;
use crate::fmi::logging::Logger;
use crate::fmi::state::{Call, Interface, State};
use crate::fmi::types::{fmi2Component, fmi2OK, fmi2Status};
use std::any::Any;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// One instance as the importer holds it: the model behind [`Component`], its logger,
/// and whether a panic has made it unusable.
pub struct Handle {
    logger: Logger,
    component: Box<dyn Component>,
    /// The component's interface, fixed at instantiation; kept here so that the state check
    /// of every call asks the component one thing, not two.
    interface: Interface,
    poisoned: bool,
}

impl Handle {
    pub fn new(logger: Logger, component: Box<dyn Component>) -> Box<Self> {
        Box::new(Self {
            logger,
            interface: component.interface(),
            component,
            poisoned: false,
        })
    }

    pub fn into_raw(self: Box<Self>) -> fmi2Component {
        Box::into_raw(self).cast()
    }

    /// # Safety
    /// `c` is NULL or came from [`Handle::into_raw`] and has not been freed, and no other
    /// call uses it for `'a`: the standard forbids concurrent calls on one instance, and
    /// a callback (the logger) calling back into the instance that is logging is such a
    /// call too, which the standard's callbacks have no reason to make.
    pub unsafe fn from_raw<'a>(c: fmi2Component) -> Option<&'a mut Handle> {
        // SAFETY: by the contract above, a non-NULL `c` is a live, exclusive `Handle`.
        unsafe { c.cast::<Handle>().as_mut() }
    }

    /// # Safety
    /// As for [`Handle::from_raw`]; `c` is not used again afterwards.
    pub unsafe fn free(c: fmi2Component) {
        if c.is_null() {
            return;
        }
        // SAFETY: by the contract above, `c` is the pointer of a leaked `Box<Handle>`.
        let handle = unsafe { Box::from_raw(c.cast::<Handle>()) };
        handle.logger.trace(Call::FreeInstance.name());
        // A panicking drop must not unwind into C; the memory is lost then, nothing else.
        let _ = catch_unwind(AssertUnwindSafe(move || drop(handle)));
    }

    pub fn logger(&self) -> &Logger {
        &self.logger
    }

    /// Runs `body` as `call`: refused in a state the call is not allowed in (a poisoned
    /// instance is in [`State::Poisoned`]), traced under `logCalls`, panics caught (and the
    /// instance poisoned until a reset or a restored state), and the outcome logged once and
    /// mapped to its status.
    ///
    /// Everything but the success path is out of line ([`Handle::refuse`],
    /// [`Handle::panicked`], [`Logger::report`]): inlined into each export, the guard is a
    /// few tests around the call.
    #[inline(always)]
    pub fn call(
        &mut self,
        call: Call,
        body: impl FnOnce(&mut dyn Component, &mut Logger) -> Result<(), FmiError>,
    ) -> fmi2Status {
        self.logger.trace(call.name());
        let state = if self.poisoned {
            State::Poisoned
        } else {
            self.component.state()
        };
        if !call.allowed(self.interface, state) {
            return self.refuse(call, state);
        }
        let component = &mut *self.component;
        let logger = &mut self.logger;
        match catch_unwind(AssertUnwindSafe(|| body(component, logger))) {
            Ok(Ok(())) => {
                // Both replace the instance data as a whole: nothing half-updated is left.
                if matches!(call, Call::Reset | Call::SetFmuState) {
                    self.poisoned = false;
                }
                fmi2OK
            }
            Ok(Err(error)) => self.logger.report(call.name(), &error),
            Err(payload) => self.panicked(call, payload),
        }
    }

    #[cold]
    #[inline(never)]
    fn refuse(&self, call: Call, state: State) -> fmi2Status {
        self.logger
            .report(call.name(), &FmiError::IllegalCallSequence { state })
    }

    #[cold]
    #[inline(never)]
    fn panicked(&mut self, call: Call, payload: Box<dyn Any + Send>) -> fmi2Status {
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
