//! The FMI 3.0 C types, under the names the standard's `fmi3PlatformTypes.h` and
//! `fmi3FunctionTypes.h` give them.
//!
//! `fmi3Boolean` and `fmi3Clock` are C `bool`s: one byte. They are declared `u8` here, so
//! that a byte other than 0 or 1 from an importer is read as what it is (non-zero is true),
//! never as a Rust `bool` it would be undefined behaviour to hold.

#![allow(non_camel_case_types, non_upper_case_globals, non_snake_case)]

use std::ffi::{c_char, c_int, c_void};

pub type fmi3Instance = *mut c_void;
pub type fmi3InstanceEnvironment = *mut c_void;
pub type fmi3FMUState = *mut c_void;
pub type fmi3ValueReference = u32;
pub type fmi3Float32 = f32;
pub type fmi3Float64 = f64;
pub type fmi3Int8 = i8;
pub type fmi3UInt8 = u8;
pub type fmi3Int16 = i16;
pub type fmi3UInt16 = u16;
pub type fmi3Int32 = i32;
pub type fmi3UInt32 = u32;
pub type fmi3Int64 = i64;
pub type fmi3UInt64 = u64;
/// A C `bool`, read as a byte (non-zero is true).
pub type fmi3Boolean = u8;
pub type fmi3Char = c_char;
pub type fmi3String = *const fmi3Char;
pub type fmi3Byte = u8;
pub type fmi3Binary = *const fmi3Byte;
/// A C `bool`, read as a byte: `fmi3ClockActive` or `fmi3ClockInactive`.
pub type fmi3Clock = u8;

pub const fmi3True: fmi3Boolean = 1;
pub const fmi3False: fmi3Boolean = 0;
pub const fmi3ClockActive: fmi3Clock = 1;
pub const fmi3ClockInactive: fmi3Clock = 0;

/// `fmi3Status` (a C enum, hence `int`-sized); the same numbers as `fmi2Status`'s first five,
/// which lets both versions share the guard that maps errors to a status.
pub type fmi3Status = c_int;
pub const fmi3OK: fmi3Status = 0;
pub const fmi3Warning: fmi3Status = 1;
pub const fmi3Discard: fmi3Status = 2;
pub const fmi3Error: fmi3Status = 3;
pub const fmi3Fatal: fmi3Status = 4;

/// `fmi3DependencyKind`.
pub type fmi3DependencyKind = c_int;

/// `fmi3IntervalQualifier`.
pub type fmi3IntervalQualifier = c_int;
pub const fmi3IntervalNotYetKnown: fmi3IntervalQualifier = 0;
pub const fmi3IntervalUnchanged: fmi3IntervalQualifier = 1;
pub const fmi3IntervalChanged: fmi3IntervalQualifier = 2;

/// `fmi3LogMessageCallback`: not variadic; the message is shown as it is.
pub type fmi3LogMessageCallback =
    Option<unsafe extern "C" fn(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String)>;

/// `fmi3ClockUpdateCallback` (Scheduled Execution, which this FMU does not offer).
pub type fmi3ClockUpdateCallback = Option<unsafe extern "C" fn(fmi3InstanceEnvironment)>;

/// `fmi3IntermediateUpdateCallback` (never called: no variable has `intermediateUpdate`).
pub type fmi3IntermediateUpdateCallback = Option<
    unsafe extern "C" fn(
        fmi3InstanceEnvironment,
        fmi3Float64,
        fmi3Boolean,
        fmi3Boolean,
        fmi3Boolean,
        fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Float64,
    ),
>;

/// `fmi3LockPreemptionCallback` (Scheduled Execution only).
pub type fmi3LockPreemptionCallback = Option<unsafe extern "C" fn()>;
/// `fmi3UnlockPreemptionCallback` (Scheduled Execution only).
pub type fmi3UnlockPreemptionCallback = Option<unsafe extern "C" fn()>;
