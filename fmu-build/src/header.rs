//! What makes `include/hdd_servo.h` self-contained: the FMI 2.0 types written out under the
//! standard's own include guards, the standard's `fmi2XxxTYPE` function types, and the
//! rustdoc of the exports turned into C documentation.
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
            .filter(|name| name.starts_with("fmi2"))?;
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
/// for every standard function that is not exported.
fn standard_types(exported: &[Prototype]) -> String {
    let mut out = String::new();
    let mut line = |text: &str| {
        out.push_str(text);
        out.push('\n');
    };
    line("");
    line("/* The FMI 2.0 types, as the standard's fmi2TypesPlatform.h defines them (default");
    line(" * platform), unless that header was included first. */");
    line("#ifndef fmi2TypesPlatform_h");
    line("#define fmi2TypesPlatform_h");
    line("");
    line("#define fmi2TypesPlatform \"default\"");
    for (c_type, name) in PLATFORM_TYPEDEFS {
        line(&format!("typedef {c_type}{name};"));
    }
    for (name, value) in named!(fmi2True, fmi2False) {
        line(&format!("#define {name} {value}"));
    }
    line("");
    line("#endif /* fmi2TypesPlatform_h */");
    line("");
    line("/* The types of the standard's fmi2FunctionTypes.h, unless that header was included");
    line(" * first: enums, callbacks, structs, and the function types (fmi2XxxTYPE) for loading");
    line(" * an FMU with dlsym. */");
    line("#ifndef fmi2FunctionTypes_h");
    line("#define fmi2FunctionTypes_h");
    line("");
    line("#ifdef __cplusplus");
    line("extern \"C\" {");
    line("#endif");
    line("");
    let enums: [(&str, &[(&str, i32)]); 3] = [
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
    for (name, enumerators) in enums {
        line("typedef enum {");
        let rows: Vec<String> = enumerators
            .iter()
            .map(|(enumerator, value)| format!("    {enumerator} = {value}"))
            .collect();
        line(&rows.join(",\n"));
        line(&format!("}} {name};"));
        line("");
    }
    for (ret, name, args) in CALLBACK_TYPES {
        line(&format!("typedef {ret}(*{name})({args});"));
    }
    for (name, members) in STRUCTS {
        line("");
        line("typedef struct {");
        for (c_type, member) in members {
            line(&format!("    {c_type}{member};"));
        }
        line(&format!("}} {name};"));
    }
    line("");
    let mut functions: Vec<Prototype> = exported.to_vec();
    functions.extend(
        UNEXPORTED_FUNCTIONS
            .iter()
            .filter_map(|text| Prototype::parse(text))
            .filter(|p| !exported.iter().any(|e| e.name == p.name)),
    );
    for function in &functions {
        line(&function.type_definition());
    }
    line("");
    line("#ifdef __cplusplus");
    line("}  /* extern \"C\" */");
    line("#endif");
    line("");
    line("#endif /* fmi2FunctionTypes_h */");
    out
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
