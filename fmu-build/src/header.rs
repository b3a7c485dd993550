//! What makes `include/hdd_servo.h` self-contained: the FMI 2.0 and 3.0 types written out
//! under the standard's own include guards, the standard's `fmi2XxxTYPE` and `fmi3XxxTYPE`
//! function types, and the rustdoc of the exports turned into C documentation.
//!
//! cbindgen writes the prototypes of the exported functions; [`finish`] puts the types in
//! front of them. The definitions are those of the standard's `fmi2TypesPlatform.h` and
//! `fmi2FunctionTypes.h`, guarded by `fmi2TypesPlatform_h` and `fmi2FunctionTypes_h` as those
//! headers guard themselves: whichever comes first defines the types and the other skips
//! them, so `hdd_servo.h` may be included before or after the standard's headers, or alone.
//! The C tests check every definition against the standard's (`tests/c/check_types.cpp`).

use crate::error::Error;
use hdd_servo_fmu::fmi::types::{
    fmi2CoSimulation, fmi2Discard, fmi2DoStepStatus, fmi2Error, fmi2False, fmi2Fatal,
    fmi2LastSuccessfulTime, fmi2ModelExchange, fmi2OK, fmi2Pending, fmi2PendingStatus,
    fmi2Terminated, fmi2True, fmi2Warning,
};
use hdd_servo_fmu::fmi3::types::{
    fmi3Discard, fmi3Error, fmi3Fatal, fmi3IntervalChanged, fmi3IntervalNotYetKnown,
    fmi3IntervalUnchanged, fmi3OK, fmi3Warning,
};

/// Where cbindgen leaves room for the types (its `after_includes`); replaced by [`finish`].
pub const TYPES_MARKER: &str = "/* @standard-types@ */";

/// `(name, value)` of a Rust constant, so the C enumerators take the values the exports use.
macro_rules! named {
    ($($name:ident),* $(,)?) => { [$((stringify!($name), $name)),*] };
}

/// `fmi2TypesPlatform.h`: `(C type, name)` of each typedef, in the standard's order.
const PLATFORM_TYPEDEFS: [(&str, &str); 10] = [
    ("void *", "fmi2Component"),
    ("void *", "fmi2ComponentEnvironment"),
    ("void *", "fmi2FMUstate"),
    ("unsigned int ", "fmi2ValueReference"),
    ("double ", "fmi2Real"),
    ("int ", "fmi2Integer"),
    ("int ", "fmi2Boolean"),
    ("char ", "fmi2Char"),
    ("const fmi2Char *", "fmi2String"),
    ("char ", "fmi2Byte"),
];

/// The callback pointer types of `fmi2FunctionTypes.h`: `(return type, name, parameters)`.
const CALLBACK_TYPES: [(&str, &str, &str); 4] = [
    (
        "void ",
        "fmi2CallbackLogger",
        "fmi2ComponentEnvironment componentEnvironment, fmi2String instanceName, \
         fmi2Status status, fmi2String category, fmi2String message, ...",
    ),
    (
        "void *",
        "fmi2CallbackAllocateMemory",
        "size_t nobj, size_t size",
    ),
    ("void ", "fmi2CallbackFreeMemory", "void *obj"),
    (
        "void ",
        "fmi2StepFinished",
        "fmi2ComponentEnvironment componentEnvironment, fmi2Status status",
    ),
];

/// The structs of `fmi2FunctionTypes.h`: name and `(member type, member)` rows.
const STRUCTS: [(&str, &[(&str, &str)]); 2] = [
    (
        "fmi2CallbackFunctions",
        &[
            ("fmi2CallbackLogger ", "logger"),
            ("fmi2CallbackAllocateMemory ", "allocateMemory"),
            ("fmi2CallbackFreeMemory ", "freeMemory"),
            ("fmi2StepFinished ", "stepFinished"),
            ("fmi2ComponentEnvironment ", "componentEnvironment"),
        ],
    ),
    (
        "fmi2EventInfo",
        &[
            ("fmi2Boolean ", "newDiscreteStatesNeeded"),
            ("fmi2Boolean ", "terminateSimulation"),
            ("fmi2Boolean ", "nominalsOfContinuousStatesChanged"),
            ("fmi2Boolean ", "valuesOfContinuousStatesChanged"),
            ("fmi2Boolean ", "nextEventTimeDefined"),
            ("fmi2Real ", "nextEventTime"),
        ],
    ),
];

/// The standard's functions this library does not export (Model Exchange), as prototypes:
/// `fmi2FunctionTypes.h` defines a `TYPE` for each, so a header standing in for it must too.
/// An entry whose function becomes an export is taken from cbindgen's prototype instead.
const UNEXPORTED_FUNCTIONS: [&str; 10] = [
    "fmi2Status fmi2EnterEventMode(fmi2Component c)",
    "fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo)",
    "fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)",
    "fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, \
     fmi2Boolean noSetFMUStatePriorToCurrentPoint, fmi2Boolean *enterEventMode, \
     fmi2Boolean *terminateSimulation)",
    "fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)",
    "fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real *x, size_t nx)",
    "fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real *derivatives, size_t nx)",
    "fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real *eventIndicators, size_t ni)",
    "fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real *x, size_t nx)",
    "fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real *x_nominal, \
     size_t nx)",
];

/// `fmi3PlatformTypes.h`: `(C type, name)` of each typedef, in the standard's order.
const FMI3_PLATFORM_TYPEDEFS: [(&str, &str); 20] = [
    ("void *", "fmi3Instance"),
    ("void *", "fmi3InstanceEnvironment"),
    ("void *", "fmi3FMUState"),
    ("uint32_t ", "fmi3ValueReference"),
    ("float ", "fmi3Float32"),
    ("double ", "fmi3Float64"),
    ("int8_t ", "fmi3Int8"),
    ("uint8_t ", "fmi3UInt8"),
    ("int16_t ", "fmi3Int16"),
    ("uint16_t ", "fmi3UInt16"),
    ("int32_t ", "fmi3Int32"),
    ("uint32_t ", "fmi3UInt32"),
    ("int64_t ", "fmi3Int64"),
    ("uint64_t ", "fmi3UInt64"),
    ("bool ", "fmi3Boolean"),
    ("char ", "fmi3Char"),
    ("const fmi3Char *", "fmi3String"),
    ("uint8_t ", "fmi3Byte"),
    ("const fmi3Byte *", "fmi3Binary"),
    ("bool ", "fmi3Clock"),
];

/// The callback pointer types of `fmi3FunctionTypes.h`: `(return type, name, parameters)`.
const FMI3_CALLBACK_TYPES: [(&str, &str, &str); 5] = [
    (
        "void ",
        "fmi3LogMessageCallback",
        "fmi3InstanceEnvironment instanceEnvironment, fmi3Status status, \
         fmi3String category, fmi3String message",
    ),
    (
        "void ",
        "fmi3ClockUpdateCallback",
        "fmi3InstanceEnvironment instanceEnvironment",
    ),
    (
        "void ",
        "fmi3IntermediateUpdateCallback",
        "fmi3InstanceEnvironment instanceEnvironment, fmi3Float64 intermediateUpdateTime, \
         fmi3Boolean intermediateVariableSetRequested, \
         fmi3Boolean intermediateVariableGetAllowed, fmi3Boolean intermediateStepFinished, \
         fmi3Boolean canReturnEarly, fmi3Boolean *earlyReturnRequested, \
         fmi3Float64 *earlyReturnTime",
    ),
    ("void ", "fmi3LockPreemptionCallback", "void"),
    ("void ", "fmi3UnlockPreemptionCallback", "void"),
];

/// `fmi3DependencyKind`'s enumerators, in the standard's order (its values 0 to 5).
const FMI3_DEPENDENCY_KINDS: [&str; 6] = [
    "fmi3Independent",
    "fmi3Constant",
    "fmi3Fixed",
    "fmi3Tunable",
    "fmi3Discrete",
    "fmi3Dependent",
];

/// One C function prototype as cbindgen writes it: `head(args)`, where `head` ends in `name`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Prototype {
    pub head: String,
    pub name: String,
    pub args: String,
}

impl Prototype {
    /// Parses `ret name(args)` (no trailing `;`); `None` for anything else.
    pub fn parse(text: &str) -> Option<Self> {
        let text = text.trim();
        let open = text.find('(')?;
        let args = text[open + 1..].strip_suffix(')')?;
        let head = text[..open].trim_end();
        let name = head
            .rsplit(|c: char| c.is_whitespace() || c == '*')
            .next()
            .filter(|name| name.starts_with("fmi2") || name.starts_with("fmi3"))?;
        if head.len() == name.len() || text.contains(['{', ';']) || head.starts_with("typedef") {
            return None;
        }
        Some(Self {
            name: name.to_owned(),
            head: head.to_owned(),
            args: args.to_owned(),
        })
    }

    /// The standard's function type of this function: `typedef ret nameTYPE(args);`.
    fn type_definition(&self) -> String {
        format!("typedef {}TYPE({});", self.head, self.args)
    }
}

/// The function prototypes in `header`, one per line as cbindgen writes them (`args = "horizontal"`).
pub fn prototypes(header: &str) -> Vec<Prototype> {
    header
        .lines()
        .filter_map(|line| line.strip_suffix(';'))
        .filter_map(Prototype::parse)
        .collect()
}

/// cbindgen's output made self-contained and C-documented.
pub fn finish(generated: &str) -> Result<String, Error> {
    let exported = prototypes(generated);
    let types = standard_types(&exported);
    if generated.matches(TYPES_MARKER).count() != 1 {
        return Err(Error::HeaderDoc {
            text: format!("cbindgen's output lacks the one `{TYPES_MARKER}`"),
        });
    }
    c_documentation(&generated.replace(TYPES_MARKER, types.trim_end()))
}

/// The standard's type definitions, with a function type for every exported prototype and
/// for every standard function that is not exported: FMI 2.0's, then FMI 3.0's (whose
/// functions the library exports all).
fn standard_types(exported: &[Prototype]) -> String {
    let (fmi3_functions, fmi2_functions): (Vec<Prototype>, Vec<Prototype>) = exported
        .iter()
        .cloned()
        .partition(|p| p.name.starts_with("fmi3"));
    let mut functions = fmi2_functions.clone();
    functions.extend(
        UNEXPORTED_FUNCTIONS
            .iter()
            .filter_map(|text| Prototype::parse(text))
            .filter(|p| !fmi2_functions.iter().any(|e| e.name == p.name)),
    );
    let fmi2_enums: [(&str, &[(&str, i32)]); 3] = [
        (
            "fmi2Status",
            &named!(
                fmi2OK,
                fmi2Warning,
                fmi2Discard,
                fmi2Error,
                fmi2Fatal,
                fmi2Pending
            ),
        ),
        ("fmi2Type", &named!(fmi2ModelExchange, fmi2CoSimulation)),
        (
            "fmi2StatusKind",
            &named!(
                fmi2DoStepStatus,
                fmi2PendingStatus,
                fmi2LastSuccessfulTime,
                fmi2Terminated
            ),
        ),
    ];
    let fmi2_true = [fmi2True, fmi2False].map(|v| v.to_string());
    let dependency_kinds: Vec<(&str, i32)> =
        FMI3_DEPENDENCY_KINDS.iter().copied().zip(0..).collect();
    let fmi3_enums: [(&str, &[(&str, i32)]); 3] = [
        (
            "fmi3Status",
            &named!(fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal),
        ),
        ("fmi3DependencyKind", &dependency_kinds),
        (
            "fmi3IntervalQualifier",
            &named!(
                fmi3IntervalNotYetKnown,
                fmi3IntervalUnchanged,
                fmi3IntervalChanged
            ),
        ),
    ];
    let mut out = String::new();
    platform_types(
        &mut out,
        &PlatformTypes {
            guard: "fmi2TypesPlatform_h",
            comment: &[
                "/* The FMI 2.0 types, as the standard's fmi2TypesPlatform.h defines them (default",
                " * platform), unless that header was included first. */",
            ],
            preamble: &["#define fmi2TypesPlatform \"default\""],
            typedefs: &PLATFORM_TYPEDEFS,
            defines: &[("fmi2True", &fmi2_true[0]), ("fmi2False", &fmi2_true[1])],
        },
    );
    function_types(
        &mut out,
        &FunctionTypes {
            guard: "fmi2FunctionTypes_h",
            comment: &[
                "/* The types of the standard's fmi2FunctionTypes.h, unless that header was included",
                " * first: enums, callbacks, structs, and the function types (fmi2XxxTYPE) for loading",
                " * an FMU with dlsym. */",
            ],
            enums: &fmi2_enums,
            callbacks: &CALLBACK_TYPES,
            structs: &STRUCTS,
            functions: &functions,
        },
    );
    platform_types(
        &mut out,
        &PlatformTypes {
            guard: "fmi3PlatformTypes_h",
            comment: &[
                "/* The FMI 3.0 types, as the standard's fmi3PlatformTypes.h defines them, unless that",
                " * header was included first. */",
            ],
            preamble: &["#include <stdbool.h>", "#include <stdint.h>", ""],
            typedefs: &FMI3_PLATFORM_TYPEDEFS,
            defines: &[
                ("fmi3True", "true"),
                ("fmi3False", "false"),
                ("fmi3ClockActive", "true"),
                ("fmi3ClockInactive", "false"),
            ],
        },
    );
    function_types(
        &mut out,
        &FunctionTypes {
            guard: "fmi3FunctionTypes_h",
            comment: &[
                "/* The types of the standard's fmi3FunctionTypes.h, unless that header was included",
                " * first: enums, callbacks, and the function types (fmi3XxxTYPE). */",
            ],
            enums: &fmi3_enums,
            callbacks: &FMI3_CALLBACK_TYPES,
            structs: &[],
            functions: &fmi3_functions,
        },
    );
    out
}

/// What a version's `…PlatformTypes.h` stand-in writes, under that header's guard.
struct PlatformTypes<'a> {
    guard: &'a str,
    comment: &'a [&'a str],
    /// Lines after the guard: a platform name, the C headers the types need.
    preamble: &'a [&'a str],
    typedefs: &'a [(&'a str, &'a str)],
    defines: &'a [(&'a str, &'a str)],
}

/// What a version's `…FunctionTypes.h` stand-in writes, under that header's guard.
struct FunctionTypes<'a> {
    guard: &'a str,
    comment: &'a [&'a str],
    enums: &'a [(&'a str, &'a [(&'a str, i32)])],
    callbacks: &'a [(&'a str, &'a str, &'a str)],
    structs: &'a [(&'a str, &'a [(&'a str, &'a str)])],
    functions: &'a [Prototype],
}

fn push_line(out: &mut String, text: &str) {
    out.push_str(text);
    out.push('\n');
}

fn platform_types(out: &mut String, types: &PlatformTypes<'_>) {
    push_line(out, "");
    for text in types.comment {
        push_line(out, text);
    }
    push_line(out, &format!("#ifndef {}", types.guard));
    push_line(out, &format!("#define {}", types.guard));
    push_line(out, "");
    for text in types.preamble {
        push_line(out, text);
    }
    for (c_type, name) in types.typedefs {
        push_line(out, &format!("typedef {c_type}{name};"));
    }
    for (name, value) in types.defines {
        push_line(out, &format!("#define {name} {value}"));
    }
    push_line(out, "");
    push_line(out, &format!("#endif /* {} */", types.guard));
}

fn function_types(out: &mut String, types: &FunctionTypes<'_>) {
    push_line(out, "");
    for text in types.comment {
        push_line(out, text);
    }
    push_line(out, &format!("#ifndef {}", types.guard));
    push_line(out, &format!("#define {}", types.guard));
    push_line(out, "");
    push_line(out, "#ifdef __cplusplus");
    push_line(out, "extern \"C\" {");
    push_line(out, "#endif");
    push_line(out, "");
    for (name, enumerators) in types.enums {
        push_line(out, "typedef enum {");
        let rows: Vec<String> = enumerators
            .iter()
            .map(|(enumerator, value)| format!("    {enumerator} = {value}"))
            .collect();
        push_line(out, &rows.join(",\n"));
        push_line(out, &format!("}} {name};"));
        push_line(out, "");
    }
    for (ret, name, args) in types.callbacks {
        push_line(out, &format!("typedef {ret}(*{name})({args});"));
    }
    for (name, members) in types.structs {
        push_line(out, "");
        push_line(out, "typedef struct {");
        for (c_type, member) in members.iter() {
            push_line(out, &format!("    {c_type}{member};"));
        }
        push_line(out, &format!("}} {name};"));
    }
    push_line(out, "");
    for function in types.functions {
        push_line(out, &function.type_definition());
    }
    push_line(out, "");
    push_line(out, "#ifdef __cplusplus");
    push_line(out, "}  /* extern \"C\" */");
    push_line(out, "#endif");
    push_line(out, "");
    push_line(out, &format!("#endif /* {} */", types.guard));
}

/// The exports' rustdoc as C documentation: a `# Safety` section becomes the Doxygen
/// precondition `@pre`; any other section heading, Rust path or intra-doc link is an error,
/// to be reworded at the export, since a C reader cannot follow it.
fn c_documentation(header: &str) -> Result<String, Error> {
    let mut out = String::with_capacity(header.len());
    let mut precondition_next = false;
    for line in header.lines() {
        let text = line.trim_start().strip_prefix('*').map(str::trim);
        match text {
            Some("# Safety") => {
                precondition_next = true;
                continue;
            }
            Some(heading) if heading.starts_with('#') => {
                return Err(Error::HeaderDoc {
                    text: format!("rustdoc heading `{heading}` has no C form"),
                });
            }
            Some(text) if text.contains("::") || text.contains("[`") || text.contains("](") => {
                return Err(Error::HeaderDoc {
                    text: format!("Rust path or link in `{text}`"),
                });
            }
            Some(text) if precondition_next && !text.is_empty() => {
                precondition_next = false;
                let indent = &line[..line.len() - line.trim_start().len()];
                out.push_str(&format!("{indent}* @pre {text}\n"));
                continue;
            }
            _ => {}
        }
        out.push_str(line);
        out.push('\n');
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prototypes_are_parsed_and_typed_as_the_standard_names_them() {
        let p = Prototype::parse("const char *fmi2GetVersion(void)").unwrap();
        assert_eq!(p.name, "fmi2GetVersion");
        assert_eq!(
            p.type_definition(),
            "typedef const char *fmi2GetVersionTYPE(void);"
        );
        assert!(Prototype::parse("typedef int fmi2X(void)").is_none());
        assert!(Prototype::parse("fmi2Status fmi2Reset(fmi2Component c) { }").is_none());
        assert!(Prototype::parse("fmi2Reset(void)").is_none());
        for text in UNEXPORTED_FUNCTIONS {
            assert!(Prototype::parse(text).is_some(), "{text}");
        }
    }

    #[test]
    fn an_export_replaces_the_written_out_function_type() {
        let exported =
            [Prototype::parse("fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t)").unwrap()];
        let types = standard_types(&exported);
        assert_eq!(types.matches("fmi2SetTimeTYPE").count(), 1);
        assert!(types.contains("typedef fmi2Status fmi2SetTimeTYPE(fmi2Component c, fmi2Real t);"));
        assert!(types.contains("fmi2EnterEventModeTYPE"));
    }

    #[test]
    fn safety_sections_become_preconditions_and_rust_paths_are_refused() {
        let doc = "/**\n * `f`.\n *\n * # Safety\n * `c` is live;\n * and more.\n */\n";
        assert_eq!(
            c_documentation(doc).unwrap(),
            "/**\n * `f`.\n *\n * @pre `c` is live;\n * and more.\n */\n"
        );
        for bad in [
            " * # Panics",
            " * among [`crate::models::REGISTRY`].",
            " * see [x](y)",
        ] {
            assert!(c_documentation(bad).is_err(), "{bad}");
        }
    }
}
