//! The generated `modelDescription.xml`, parsed back with quick-xml's event reader (not the
//! serde structs that wrote it) and checked against the variable tables and the standard.

use hdd_servo_fmu::fmi::description::{documentation_html, model_description_xml};
use hdd_servo_fmu::fmi::logging::LOG_CATEGORIES;
use hdd_servo_fmu::fmi::model::{
    guid, Access, Causality, Model, ModelError, ValueReference, Variability, Variable,
};
use hdd_servo_fmu::fmi::units;
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::pid::PidFmu;
use hdd_servo_fmu::models::plant::PlantFmu;
use quick_xml::events::{BytesStart, Event};
use quick_xml::{Reader, XmlVersion};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};

/// A parsed element: name, attributes in document order, children.
#[derive(Debug)]
struct Element {
    name: String,
    attributes: Vec<(String, String)>,
    children: Vec<Element>,
}

impl Element {
    fn from_start(start: &BytesStart<'_>) -> Self {
        let attributes = start
            .attributes()
            .map(|a| {
                let a = a.expect("well-formed attribute");
                let key = a.key.as_ref().to_owned();
                let value = a
                    .normalized_value(XmlVersion::Explicit1_0)
                    .expect("valid value")
                    .into_owned();
                (key, value)
            })
            .collect();
        Self {
            name: start.name().as_ref().to_owned(),
            attributes,
            children: Vec::new(),
        }
    }

    fn attr(&self, key: &str) -> Option<&str> {
        self.attributes
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn expect_attr(&self, key: &str) -> &str {
        self.attr(key)
            .unwrap_or_else(|| panic!("<{}> lacks {key}", self.name))
    }

    fn children_named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Element> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }

    fn child<'a>(&'a self, name: &'a str) -> &'a Element {
        let mut found = self.children_named(name);
        let first = found
            .next()
            .unwrap_or_else(|| panic!("<{}> lacks <{name}>", self.name));
        assert!(found.next().is_none(), "<{}> has two <{name}>", self.name);
        first
    }
}

/// The root element, and the text before it (declaration and comments) as read.
fn parse(xml: &str) -> (Element, Vec<String>) {
    let mut reader = Reader::from_str(xml);
    let mut stack: Vec<Element> = Vec::new();
    let mut prolog = Vec::new();
    loop {
        match reader.read_event().expect("well-formed XML") {
            Event::Decl(d) => prolog.push(format!(
                "decl version={} encoding={}",
                d.version().expect("version"),
                d.encoding().expect("encoding").expect("encoding")
            )),
            Event::Comment(c) if stack.is_empty() => prolog.push(c.trim().to_owned()),
            Event::Start(s) => stack.push(Element::from_start(&s)),
            Event::Empty(s) => {
                let element = Element::from_start(&s);
                stack
                    .last_mut()
                    .expect("an empty root element")
                    .children
                    .push(element);
            }
            Event::End(_) => {
                let done = stack.pop().expect("balanced tags");
                match stack.last_mut() {
                    Some(parent) => parent.children.push(done),
                    None => return (done, prolog),
                }
            }
            Event::Eof => panic!("document ended inside an element"),
            _ => {}
        }
    }
}

fn causality(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Local => "local",
    }
}

fn variability(v: Variability) -> &'static str {
    match v {
        Variability::Fixed => "fixed",
        Variability::Tunable => "tunable",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

/// The `ScalarVariable`s of a document.
fn scalar_variables(root: &Element) -> Vec<&Element> {
    root.child("ModelVariables")
        .children_named("ScalarVariable")
        .collect()
}

/// The single type element (`Real`, `Integer`, `Boolean`) of a `ScalarVariable`.
fn type_element(sv: &Element) -> &Element {
    assert_eq!(sv.children.len(), 1, "{sv:?}");
    &sv.children[0]
}

/// Space-separated 1-based indices, as `dependencies` holds them.
fn indices(list: &str) -> Vec<usize> {
    list.split_whitespace()
        .map(|i| i.parse().expect("an index"))
        .collect()
}

fn check_variables_match_table<M: Model>() {
    let (root, _) = parse(&model_description_xml::<M>());
    let svs = scalar_variables(&root);
    let table = M::variables();
    assert_eq!(svs.len(), table.len(), "{}", M::MODEL_IDENTIFIER);
    let mut names = HashSet::new();
    let mut vrs = HashSet::new();
    for (sv, v) in svs.iter().zip(table) {
        let id = format!("{}.{}", M::MODEL_IDENTIFIER, v.name);
        assert_eq!(sv.expect_attr("name"), v.name, "{id}");
        assert_eq!(
            sv.expect_attr("valueReference").parse::<ValueReference>(),
            Ok(v.value_reference),
            "{id}"
        );
        assert_eq!(sv.expect_attr("causality"), causality(v.causality), "{id}");
        assert_eq!(
            sv.expect_attr("variability"),
            variability(v.variability),
            "{id}"
        );
        let description = sv.expect_attr("description");
        assert_eq!(description, v.description, "{id}");
        assert!(description.len() >= 10, "{id}: description too thin");
        let ty = type_element(sv);
        assert_eq!(ty.name, v.type_name(), "{id}");
        assert_eq!(ty.attr("unit"), v.unit, "{id}");
        assert!(names.insert(v.name), "{id}: name repeated");
        assert!(
            vrs.insert(v.value_reference),
            "{id}: value reference repeated"
        );
    }
}

#[test]
fn every_table_row_appears_once_with_its_attributes() {
    check_variables_match_table::<PlantFmu>();
    check_variables_match_table::<AdaptiveFmu>();
    check_variables_match_table::<PidFmu>();
}

/// The standard's rules for `initial` and `start` (FMI 2.0 §2.2.7), as this project uses them.
fn check_initial_and_start<M: Model>() {
    let (root, _) = parse(&model_description_xml::<M>());
    for sv in scalar_variables(&root) {
        let name = sv.expect_attr("name");
        let start = type_element(sv).attr("start");
        match sv.expect_attr("causality") {
            "parameter" => {
                assert_eq!(sv.attr("initial"), Some("exact"), "{name}");
                assert!(start.is_some(), "{name}: parameter without start");
            }
            "input" => {
                assert_eq!(sv.attr("initial"), None, "{name}: inputs take no initial");
                assert!(start.is_some(), "{name}: input without start");
            }
            // Outputs, and the state derivatives of a Model Exchange model.
            "output" | "local" => {
                assert_eq!(sv.attr("initial"), Some("calculated"), "{name}");
                assert_eq!(start, None, "{name}: calculated with a start value");
                assert_eq!(sv.expect_attr("variability"), "continuous", "{name}");
            }
            other => panic!("{name}: unexpected causality {other}"),
        }
        if type_element(sv).name != "Real" {
            assert_ne!(sv.expect_attr("variability"), "continuous", "{name}");
        }
    }
}

#[test]
fn initial_and_start_follow_the_standard() {
    check_initial_and_start::<PlantFmu>();
    check_initial_and_start::<AdaptiveFmu>();
    check_initial_and_start::<PidFmu>();
}

/// Start values are the getters of `M::new()`, written so they parse back exactly.
fn check_start_values_round_trip<M: Model>() {
    let (root, _) = parse(&model_description_xml::<M>());
    let model = M::new();
    for (sv, v) in scalar_variables(&root).into_iter().zip(M::variables()) {
        let Some(start) = type_element(sv).attr("start") else {
            continue;
        };
        match &v.access {
            Access::Real { get, .. } => {
                let parsed: f64 = start.parse().expect("an xs:double");
                assert_eq!(parsed.to_bits(), get(&model).to_bits(), "{}", v.name);
            }
            Access::Integer { get, .. } => assert_eq!(start.parse(), Ok(get(&model)), "{}", v.name),
            Access::Boolean { get, .. } => {
                assert_eq!(
                    start,
                    if get(&model) { "true" } else { "false" },
                    "{}",
                    v.name
                )
            }
        }
    }
}

#[test]
fn start_values_are_the_defaults_and_round_trip() {
    check_start_values_round_trip::<PlantFmu>();
    check_start_values_round_trip::<AdaptiveFmu>();
    check_start_values_round_trip::<PidFmu>();
    // Spot checks against SPEC §1 literals, not against the code's own defaults.
    let (root, _) = parse(&model_description_xml::<PlantFmu>());
    let start = |name: &str| -> f64 {
        let sv = scalar_variables(&root)
            .into_iter()
            .find(|sv| sv.attr("name") == Some(name))
            .expect("variable present");
        type_element(sv).expect_attr("start").parse().unwrap()
    };
    assert_eq!(start("sigma1"), 1e5_f64.sqrt());
    assert_eq!(start("sigma0"), 100000.0);
    assert_eq!(start("vs"), 0.001);
}

fn check_units<M: Model>() {
    let (root, _) = parse(&model_description_xml::<M>());
    let defined: BTreeMap<&str, &Element> = root
        .child("UnitDefinitions")
        .children_named("Unit")
        .map(|u| (u.expect_attr("name"), u))
        .collect();
    let used: HashSet<&str> = M::variables().iter().filter_map(|v| v.unit).collect();
    let defined_names: HashSet<&str> = defined.keys().copied().collect();
    assert_eq!(
        defined_names,
        used,
        "{}: exactly the used units",
        M::MODEL_IDENTIFIER
    );
    for (name, unit) in defined {
        let base = unit.child("BaseUnit");
        let exponent = |k: &str| -> i8 { base.attr(k).map_or(0, |e| e.parse().unwrap()) };
        let expected = units::find(name).expect("a known unit");
        assert_eq!(
            (
                exponent("kg"),
                exponent("m"),
                exponent("s"),
                exponent("rad")
            ),
            (expected.kg, expected.m, expected.s, expected.rad),
            "{name}"
        );
        for absent in ["A", "K", "mol", "cd"] {
            assert_eq!(base.attr(absent), None, "{name}");
        }
    }
}

#[test]
fn units_used_are_exactly_the_units_defined() {
    check_units::<PlantFmu>();
    check_units::<AdaptiveFmu>();
    check_units::<PidFmu>();
    // The newton, independently of units.rs: kg·m/s².
    let (root, _) = parse(&model_description_xml::<PlantFmu>());
    let newton = root
        .child("UnitDefinitions")
        .children_named("Unit")
        .find(|u| u.attr("name") == Some("N"))
        .expect("N defined");
    let base = newton.child("BaseUnit");
    assert_eq!(
        (base.attr("kg"), base.attr("m"), base.attr("s")),
        (Some("1"), Some("1"), Some("-2"))
    );
}

/// 1-based index of each value reference, and the parsed `ModelVariables`.
fn index_by_vr(root: &Element) -> BTreeMap<ValueReference, usize> {
    scalar_variables(root)
        .iter()
        .enumerate()
        .map(|(i, sv)| (sv.expect_attr("valueReference").parse().unwrap(), i + 1))
        .collect()
}

fn check_model_structure<M: Model>() {
    let (root, _) = parse(&model_description_xml::<M>());
    let svs = scalar_variables(&root);
    let index = index_by_vr(&root);
    let structure = root.child("ModelStructure");
    let outputs: Vec<&Element> = structure
        .child("Outputs")
        .children_named("Unknown")
        .collect();
    let table_outputs: Vec<&Variable<M>> = M::variables()
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .collect();
    assert_eq!(outputs.len(), table_outputs.len());
    for (unknown, v) in outputs.iter().zip(&table_outputs) {
        let i: usize = unknown.expect_attr("index").parse().unwrap();
        assert_eq!(svs[i - 1].expect_attr("name"), v.name);
        // Present and possibly empty: absent would mean "depends on every input".
        let deps = indices(unknown.expect_attr("dependencies"));
        let mut expected: Vec<usize> = v.depends_on.iter().map(|vr| index[vr]).collect();
        expected.sort_unstable();
        assert_eq!(deps, expected, "{}", v.name);
        for d in deps {
            assert_eq!(svs[d - 1].expect_attr("causality"), "input", "{}", v.name);
        }
        assert_eq!(unknown.attr("dependenciesKind"), None);
    }
    // InitialUnknowns: exactly the calculated outputs, in index order; their dependencies are
    // knowns during initialization (inputs and exact parameters).
    let initial: Vec<&Element> = structure
        .child("InitialUnknowns")
        .children_named("Unknown")
        .collect();
    let expected: Vec<usize> = svs
        .iter()
        .enumerate()
        .filter(|(_, sv)| {
            sv.attr("causality") == Some("output") && sv.attr("initial") == Some("calculated")
        })
        .map(|(i, _)| i + 1)
        .collect();
    let listed: Vec<usize> = initial
        .iter()
        .map(|u| u.expect_attr("index").parse().unwrap())
        .collect();
    assert_eq!(listed, expected);
    for unknown in initial {
        let i: usize = unknown.expect_attr("index").parse().unwrap();
        let deps = indices(unknown.expect_attr("dependencies"));
        assert!(deps.windows(2).all(|w| w[0] < w[1]), "sorted, unique");
        for d in &deps {
            let known = svs[*d - 1];
            assert!(
                known.attr("causality") == Some("input") || known.attr("initial") == Some("exact"),
                "{} depends on {} during initialization",
                svs[i - 1].expect_attr("name"),
                known.expect_attr("name")
            );
        }
        // A direct feedthrough at run time is one during initialization too.
        let output = &table_outputs[outputs
            .iter()
            .position(|o| o.attr("index") == unknown.attr("index"))
            .unwrap()];
        for vr in output.depends_on {
            assert!(deps.contains(&index[vr]), "{}", output.name);
        }
    }
}

#[test]
fn model_structure_matches_the_tables() {
    check_model_structure::<PlantFmu>();
    check_model_structure::<AdaptiveFmu>();
    check_model_structure::<PidFmu>();
}

#[test]
fn feedthrough_is_declared_per_spec() {
    // SPEC §4: no plant output depends directly on an input; the controllers' u does on x, v.
    let deps = |xml: String, name: &str| -> Vec<String> {
        let (root, _) = parse(&xml);
        let svs = scalar_variables(&root);
        let i = svs
            .iter()
            .position(|sv| sv.attr("name") == Some(name))
            .unwrap()
            + 1;
        let unknown = root
            .child("ModelStructure")
            .child("Outputs")
            .children_named("Unknown")
            .find(|u| u.attr("index") == Some(&i.to_string()))
            .unwrap();
        indices(unknown.expect_attr("dependencies"))
            .into_iter()
            .map(|d| svs[d - 1].expect_attr("name").to_owned())
            .collect()
    };
    for output in ["x", "v", "friction", "z"] {
        assert!(deps(model_description_xml::<PlantFmu>(), output).is_empty());
    }
    let adaptive_u = deps(model_description_xml::<AdaptiveFmu>(), "u");
    assert!(adaptive_u.contains(&"x".to_owned()) && adaptive_u.contains(&"v".to_owned()));
    assert!(deps(model_description_xml::<AdaptiveFmu>(), "W_norm").is_empty());
    let pid_u = deps(model_description_xml::<PidFmu>(), "u");
    assert_eq!(pid_u, ["x", "v", "xd", "vd"]);
}

fn check_header_and_capabilities<M: Model>(tolerance: Option<&str>) {
    let xml = model_description_xml::<M>();
    assert!(xml.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<!-- generated by"));
    let (root, prolog) = parse(&xml);
    assert_eq!(
        prolog,
        [
            "decl version=1.0 encoding=UTF-8",
            "generated by `cargo xtask codegen`, do not edit"
        ]
    );
    assert_eq!(root.name, "fmiModelDescription");
    assert_eq!(root.attr("fmiVersion"), Some("2.0"));
    assert_eq!(root.attr("modelName"), Some(M::MODEL_IDENTIFIER));
    assert_eq!(root.attr("guid"), Some(guid::<M>().as_str()));
    assert_eq!(root.attr("description"), Some(M::DESCRIPTION));
    // Identity and licence, from the library's Cargo metadata (this test is in its package).
    assert_eq!(
        root.attr("generationTool"),
        Some(
            format!(
                "hdd-servo-fmu {} (cargo xtask codegen)",
                env!("CARGO_PKG_VERSION")
            )
            .as_str()
        )
    );
    assert_eq!(root.attr("version"), Some(env!("CARGO_PKG_VERSION")));
    let authors = env!("CARGO_PKG_AUTHORS");
    assert!(!authors.is_empty(), "Cargo.toml names the authors");
    assert_eq!(root.attr("author"), Some(authors));
    let copyright = root.expect_attr("copyright");
    assert!(
        copyright.starts_with("Copyright (c) 20") && copyright.ends_with(authors),
        "{copyright}"
    );
    let license = root.expect_attr("license");
    assert!(
        license.starts_with(env!("CARGO_PKG_LICENSE"))
            && license.contains("documentation/licenses/"),
        "{license}"
    );
    assert_eq!(root.attr("variableNamingConvention"), Some("flat"));
    assert_eq!(root.attr("numberOfEventIndicators"), Some("0"));
    assert_eq!(
        root.attr("generationDateAndTime"),
        None,
        "deterministic file"
    );
    assert!(root.children_named("ModelExchange").next().is_none());
    let cs = root.child("CoSimulation");
    let expected = [
        ("modelIdentifier", M::MODEL_IDENTIFIER),
        ("canHandleVariableCommunicationStepSize", "true"),
        ("canGetAndSetFMUstate", "true"),
        ("canSerializeFMUstate", "true"),
        ("canInterpolateInputs", "false"),
        ("maxOutputDerivativeOrder", "0"),
        ("canRunAsynchronuously", "false"),
        ("providesDirectionalDerivative", "false"),
        ("canBeInstantiatedOnlyOncePerProcess", "false"),
        ("canNotUseMemoryManagementFunctions", "true"),
        ("needsExecutionTool", "false"),
    ];
    assert_eq!(cs.attributes.len(), expected.len());
    for (key, value) in expected {
        assert_eq!(cs.attr(key), Some(value), "{key}");
    }
    let experiment = root.child("DefaultExperiment");
    let number = |k: &str| experiment.attr(k).map(|v| v.parse::<f64>().unwrap());
    assert_eq!(number("startTime"), Some(0.0));
    assert_eq!(number("stopTime"), Some(10.0));
    assert_eq!(number("stepSize"), Some(1e-4));
    assert_eq!(number("tolerance"), tolerance.map(|t| t.parse().unwrap()));
    let categories: Vec<(&str, &str)> = root
        .child("LogCategories")
        .children_named("Category")
        .map(|c| (c.expect_attr("name"), c.expect_attr("description")))
        .collect();
    assert_eq!(categories, LOG_CATEGORIES);
    assert!(categories.iter().any(|(n, _)| *n == "logStatusError"));
    // Schema order of the children.
    let order: Vec<&str> = root.children.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        order,
        [
            "CoSimulation",
            "UnitDefinitions",
            "LogCategories",
            "DefaultExperiment",
            "ModelVariables",
            "ModelStructure"
        ]
    );
}

#[test]
fn header_capabilities_and_default_experiment() {
    check_header_and_capabilities::<PlantFmu>(Some("1e-6"));
    check_header_and_capabilities::<AdaptiveFmu>(None);
    check_header_and_capabilities::<PidFmu>(None);
}

#[test]
fn generation_is_deterministic_and_guids_differ_between_models() {
    assert_eq!(
        model_description_xml::<AdaptiveFmu>(),
        model_description_xml::<AdaptiveFmu>()
    );
    assert_eq!(guid::<PlantFmu>(), guid::<PlantFmu>());
    let guids: HashSet<String> = [guid::<PlantFmu>(), guid::<AdaptiveFmu>(), guid::<PidFmu>()]
        .into_iter()
        .collect();
    assert_eq!(guids.len(), 3);
    for g in &guids {
        // {8-4-4-4-12} hex digits.
        let parts: Vec<usize> = g
            .trim_matches(|c| c == '{' || c == '}')
            .split('-')
            .map(str::len)
            .collect();
        assert_eq!(parts, [8, 4, 4, 4, 12], "{g}");
        assert!(g.starts_with('{') && g.ends_with('}'));
    }
}

/// A one-variable-pair model whose interface is edited by `K`, to see what moves the GUID.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Probe<const K: usize> {
    a: f64,
    b: f64,
}

fn set_a<const K: usize>(m: &mut Probe<K>, v: f64) -> Result<(), ModelError> {
    m.a = v;
    Ok(())
}

fn probe_table<const K: usize>() -> Vec<Variable<Probe<K>>> {
    let mut input = Variable {
        name: "a",
        value_reference: 0,
        description: "an input of the probe",
        causality: Causality::Input,
        variability: Variability::Continuous,
        unit: Some("m"),
        access: Access::Real {
            get: |m: &Probe<K>| m.a,
            set: Some(set_a::<K>),
        },
        depends_on: &[],
    };
    let mut output = Variable {
        name: "b",
        value_reference: 1,
        description: "an output of the probe",
        causality: Causality::Output,
        variability: Variability::Continuous,
        unit: Some("N"),
        access: Access::Real {
            get: |m: &Probe<K>| m.b,
            set: None,
        },
        depends_on: &[0],
    };
    match K {
        0 | 1 => {}
        2 => output.name = "c",
        3 => output.value_reference = 7,
        4 => output.unit = Some("m"),
        5 => output.depends_on = &[],
        6 => input.variability = Variability::Discrete,
        7 => input.causality = Causality::Parameter,
        8 => {
            output.access = Access::Integer {
                get: |_| 0,
                set: None,
            }
        }
        // Not part of the interface: only the text changes.
        9 => output.description = "the same output, described differently",
        _ => unreachable!(),
    }
    vec![input, output]
}

impl<const K: usize> Model for Probe<K> {
    const MODEL_IDENTIFIER: &'static str = "Probe";
    const DESCRIPTION: &'static str = "GUID probe";

    fn variables() -> &'static [Variable<Self>] {
        // A leak per call is fine in a test; the table is built fresh from K.
        Box::leak(probe_table::<K>().into_boxed_slice())
    }

    fn new() -> Self {
        Self::default()
    }

    fn initialize(&mut self, _: f64, _: Option<f64>) -> Result<(), ModelError> {
        Ok(())
    }

    fn do_step(&mut self, _: f64, _: f64) -> Result<(), ModelError> {
        Ok(())
    }

    fn documentation() -> &'static str {
        "<p>probe</p>"
    }
}

#[test]
fn guid_changes_exactly_when_the_interface_does() {
    let base = guid::<Probe<0>>();
    assert_eq!(guid::<Probe<1>>(), base, "same interface, other Rust type");
    assert_eq!(guid::<Probe<9>>(), base, "descriptions are not interface");
    let edited = [
        ("renamed", guid::<Probe<2>>()),
        ("value reference", guid::<Probe<3>>()),
        ("unit", guid::<Probe<4>>()),
        ("dependencies", guid::<Probe<5>>()),
        ("variability", guid::<Probe<6>>()),
        ("causality", guid::<Probe<7>>()),
        ("type", guid::<Probe<8>>()),
    ];
    let mut seen = HashSet::from([base.clone()]);
    for (what, g) in edited {
        assert!(seen.insert(g), "editing the {what} did not change the GUID");
    }
    // The probe's own description is generated and carries its GUID too.
    let (root, _) = parse(&model_description_xml::<Probe<3>>());
    assert_eq!(root.attr("guid"), Some(guid::<Probe<3>>().as_str()));
}

#[test]
fn documentation_lists_every_variable() {
    let html = documentation_html::<AdaptiveFmu>();
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains(AdaptiveFmu::documentation()));
    assert!(html.contains(&guid::<AdaptiveFmu>()));
    for v in AdaptiveFmu::variables() {
        assert!(
            html.contains(&format!(
                "<tr><td><code>{}</code></td><td>{}</td>",
                v.name, v.value_reference
            )),
            "{}",
            v.name
        );
    }
    // Table text is escaped: the descriptions' "<=" must not open a tag.
    let pid = documentation_html::<PidFmu>();
    assert!(pid.contains("|u| &lt;= u_max"));
    assert!(!pid.contains("|u| <= u_max, with"));
}

/// The plant's committed description (with Model Exchange): the `ModelExchange` element, the
/// `derivative` attributes, and `Derivatives` whose dependencies are exactly the states and
/// inputs whose change moves each derivative (found by perturbing the model, with κ > 0 so
/// that x enters through α).
#[test]
fn the_plant_describes_model_exchange_with_exact_derivative_dependencies() {
    use hdd_servo_fmu::fmi::description::model_description_xml_with_exchange;
    use hdd_servo_fmu::fmi::model::ModelExchange;
    let (root, _) = parse(&model_description_xml_with_exchange::<PlantFmu>());
    assert_eq!(root.attr("numberOfEventIndicators"), Some("1"));
    let me = root.child("ModelExchange");
    assert_eq!(me.attr("modelIdentifier"), Some("HddPlant"));
    assert_eq!(me.attr("providesDirectionalDerivative"), Some("true"));
    assert_eq!(me.attr("completedIntegratorStepNotNeeded"), Some("true"));
    let cs = root.child("CoSimulation");
    assert_eq!(cs.attr("providesDirectionalDerivative"), Some("true"));
    let svs = scalar_variables(&root);
    let index_of = |name: &str| {
        1 + svs
            .iter()
            .position(|sv| sv.attr("name") == Some(name))
            .unwrap()
    };
    for (derivative, state) in [("der(x)", "x"), ("der(v)", "v"), ("der(z)", "z")] {
        let sv = svs[index_of(derivative) - 1];
        assert_eq!(sv.attr("causality"), Some("local"));
        let expected = index_of(state).to_string();
        assert_eq!(type_element(sv).attr("derivative"), Some(expected.as_str()));
    }
    let derivatives: Vec<&Element> = root
        .child("ModelStructure")
        .child("Derivatives")
        .children_named("Unknown")
        .collect();
    let listed: Vec<usize> = derivatives
        .iter()
        .map(|u| u.expect_attr("index").parse().unwrap())
        .collect();
    assert_eq!(listed, ["der(x)", "der(v)", "der(z)"].map(index_of));

    // Which derivative moves when each known moves.
    let set = |model: &mut PlantFmu, name: &str, value: f64| {
        let row = PlantFmu::variables()
            .iter()
            .find(|v| v.name == name)
            .unwrap();
        match row.access {
            Access::Real { set: Some(set), .. } => set(model, value).unwrap(),
            _ => panic!("{name} is not settable"),
        }
    };
    let mut model = PlantFmu::new();
    set(&mut model, "kappa", 0.5);
    model.initialize(0.0, None).unwrap();
    model.set_time(0.3);
    let base_x = [0.2, 0.05, 3e-6];
    let base_u = [0.7, 0.1];
    let rates = |x: [f64; 3], u: [f64; 2]| {
        let mut m = model.clone();
        m.set_continuous_states(&x).unwrap();
        set(&mut m, "u", u[0]);
        set(&mut m, "d_ext", u[1]);
        let mut dx = [0.0; 3];
        m.derivatives(&mut dx);
        dx
    };
    let base = rates(base_x, base_u);
    let knowns = ["x", "v", "z", "u", "d_ext"];
    let mut depends: Vec<Vec<usize>> = vec![Vec::new(); 3];
    for (k, known) in knowns.iter().enumerate() {
        let (mut x, mut u) = (base_x, base_u);
        match k {
            0..=2 => x[k] *= 1.01,
            _ => u[k - 3] += 0.01,
        }
        for (i, (&moved, &was)) in rates(x, u).iter().zip(&base).enumerate() {
            if moved != was {
                depends[i].push(index_of(known));
            }
        }
    }
    for (unknown, mut expected) in derivatives.iter().zip(depends) {
        expected.sort_unstable();
        assert_eq!(
            indices(unknown.expect_attr("dependencies")),
            expected,
            "{}",
            unknown.expect_attr("index")
        );
    }
}

/// The FMI 3.0 descriptions, parsed back the same way and checked against the tables and
/// FMI 3.0.2 §2.4 (what fmpy's validation does not check).
mod fmi3 {
    use super::{causality, parse, variability, Element};
    use hdd_servo_fmu::fmi::model::{
        clocked_instantiation_token, instantiation_token, Access, Causality, Clocked, Model,
        ModelExchange, ValueReference,
    };
    use hdd_servo_fmu::fmi3::description::{
        clocked_documentation_html, clocked_model_description_xml, documentation_html,
        model_description_xml, model_description_xml_with_exchange,
    };
    use hdd_servo_fmu::fmi3::TIME_VALUE_REFERENCE;
    use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
    use hdd_servo_fmu::models::pid::PidFmu;
    use hdd_servo_fmu::models::plant::PlantFmu;
    use hdd_servo_fmu::models::servo_loop::LoopFmu;
    use std::collections::{BTreeMap, BTreeSet};

    /// One FMU's description and what it must say.
    struct Case {
        identifier: &'static str,
        xml: String,
        token: String,
        clock: Option<ValueReference>,
        clocked: &'static [ValueReference],
        /// Changed only at the ticks, not clocked.
        discrete: &'static [ValueReference],
        exchange: bool,
    }

    fn plain<M: Model>() -> Case {
        Case {
            identifier: M::MODEL_IDENTIFIER,
            xml: model_description_xml::<M>(),
            token: instantiation_token::<M>(),
            clock: None,
            clocked: &[],
            discrete: &[],
            exchange: false,
        }
    }

    fn clocked<M: Clocked>() -> Case {
        Case {
            identifier: M::CLOCKED_IDENTIFIER,
            xml: clocked_model_description_xml::<M>(),
            token: clocked_instantiation_token::<M>(),
            clock: Some(M::CLOCK.value_reference),
            clocked: M::CLOCKED_VARIABLES,
            discrete: M::DISCRETE_VARIABLES,
            exchange: false,
        }
    }

    fn cases() -> Vec<Case> {
        vec![
            Case {
                xml: model_description_xml_with_exchange::<PlantFmu>(),
                exchange: true,
                ..plain::<PlantFmu>()
            },
            plain::<AdaptiveFmu>(),
            plain::<PidFmu>(),
            plain::<LoopFmu>(),
            clocked::<AdaptiveFmu>(),
            clocked::<PidFmu>(),
        ]
    }

    /// The variable elements by value reference.
    fn variables(root: &Element) -> BTreeMap<ValueReference, &Element> {
        let mut by_vr = BTreeMap::new();
        for v in &root.child("ModelVariables").children {
            let vr = v
                .expect_attr("valueReference")
                .parse()
                .expect("a reference");
            assert!(by_vr.insert(vr, v).is_none(), "value reference {vr} twice");
        }
        by_vr
    }

    fn references(list: &str) -> Vec<ValueReference> {
        list.split_whitespace()
            .map(|vr| vr.parse().expect("a value reference"))
            .collect()
    }

    #[test]
    fn header_names_the_token_version_and_capabilities() {
        for case in cases() {
            let (root, prolog) = parse(&case.xml);
            let id = case.identifier;
            assert_eq!(root.name, "fmiModelDescription");
            assert!(prolog[1].contains("do not edit"), "{id}: {prolog:?}");
            assert_eq!(root.expect_attr("fmiVersion"), "3.0", "{id}");
            assert_eq!(root.expect_attr("modelName"), id);
            assert_eq!(root.expect_attr("instantiationToken"), case.token, "{id}");
            assert_eq!(root.attr("guid"), None, "{id}: guid is 2.0's");
            assert_eq!(root.attr("numberOfEventIndicators"), None, "{id}");
            assert_eq!(root.attr("generationDateAndTime"), None, "{id}");
            let cs = root.child("CoSimulation");
            assert_eq!(cs.expect_attr("modelIdentifier"), id);
            let event_mode = if case.clock.is_some() {
                "true"
            } else {
                "false"
            };
            assert_eq!(cs.expect_attr("hasEventMode"), event_mode, "{id}");
            assert_eq!(cs.expect_attr("canGetAndSetFMUState"), "true", "{id}");
            let jacobian = if case.exchange { "true" } else { "false" };
            assert_eq!(
                cs.expect_attr("providesDirectionalDerivatives"),
                jacobian,
                "{id}"
            );
            let me: Vec<&Element> = root.children_named("ModelExchange").collect();
            assert_eq!(me.len(), usize::from(case.exchange), "{id}");
            for me in me {
                assert_eq!(me.expect_attr("modelIdentifier"), id);
                assert_eq!(me.expect_attr("providesDirectionalDerivatives"), "true");
            }
            // Both files of a model share its log categories.
            let names: Vec<&str> = root
                .child("LogCategories")
                .children_named("Category")
                .map(|c| c.expect_attr("name"))
                .collect();
            let expected: Vec<&str> = hdd_servo_fmu::fmi::logging::LOG_CATEGORIES
                .iter()
                .map(|&(name, _)| name)
                .collect();
            assert_eq!(names, expected, "{id}");
        }
        let tokens: BTreeSet<String> = cases().into_iter().map(|c| c.token).collect();
        assert_eq!(tokens.len(), 6, "every FMU has its own token");
    }

    #[test]
    fn exactly_one_independent_variable_time_without_start() {
        for case in cases() {
            let (root, _) = parse(&case.xml);
            let independent: Vec<&Element> = root
                .child("ModelVariables")
                .children
                .iter()
                .filter(|v| v.attr("causality") == Some("independent"))
                .collect();
            assert_eq!(independent.len(), 1, "{}", case.identifier);
            let time = independent[0];
            assert_eq!(time.name, "Float64");
            assert_eq!(time.expect_attr("name"), "time");
            assert_eq!(
                time.expect_attr("valueReference"),
                TIME_VALUE_REFERENCE.to_string()
            );
            assert_eq!(time.expect_attr("variability"), "continuous");
            assert_eq!(time.attr("start"), None);
            assert_eq!(time.attr("initial"), None);
        }
    }

    /// Every row of `M`'s table appears with its 3.0 type, causality, variability and start.
    fn check_table<M: Model>(case: &Case) {
        let (root, _) = parse(&case.xml);
        let by_vr = variables(&root);
        let model = M::new();
        for row in M::variables() {
            let id = format!("{}.{}", case.identifier, row.name);
            let v = by_vr[&row.value_reference];
            assert_eq!(v.expect_attr("name"), row.name, "{id}");
            // The 2.0 row's words, naming the 3.0 function.
            assert_eq!(
                v.expect_attr("description"),
                row.description.replace("fmi2DoStep", "fmi3DoStep"),
                "{id}"
            );
            let structural = M::STRUCTURAL_PARAMETERS.contains(&row.value_reference);
            let (ty, start) = match row.access {
                Access::Real { get, .. } => ("Float64", format!("{:?}", get(&model))),
                Access::Integer { get, .. } if structural => ("UInt64", get(&model).to_string()),
                Access::Integer { get, .. } => ("Int32", get(&model).to_string()),
                Access::Boolean { get, .. } => ("Boolean", get(&model).to_string()),
            };
            assert_eq!(v.name, ty, "{id}");
            let expected_causality = if structural {
                "structuralParameter"
            } else {
                causality(row.causality)
            };
            assert_eq!(v.expect_attr("causality"), expected_causality, "{id}");
            let is_clocked = case.clocked.contains(&row.value_reference);
            let expected_variability = if is_clocked || case.discrete.contains(&row.value_reference)
            {
                "discrete"
            } else {
                variability(row.variability)
            };
            assert_eq!(v.expect_attr("variability"), expected_variability, "{id}");
            let clocks = case.clock.filter(|_| is_clocked).map(|c| c.to_string());
            assert_eq!(v.attr("clocks"), clocks.as_deref(), "{id}");
            assert_eq!(v.attr("unit"), row.unit, "{id}");
            match row.causality {
                Causality::Parameter | Causality::Input => {
                    assert_eq!(v.attr("start"), Some(start.as_str()), "{id}");
                }
                Causality::Output | Causality::Local => {
                    assert_eq!(v.attr("start"), None, "{id}");
                    assert_eq!(v.attr("initial"), Some("calculated"), "{id}");
                }
            }
        }
        let arrays = M::arrays().len();
        let extra = 1 + arrays + usize::from(case.clock.is_some());
        assert_eq!(
            by_vr.len(),
            M::variables().len() + extra,
            "{}",
            case.identifier
        );
    }

    #[test]
    fn every_table_row_appears_with_its_fmi3_type_and_start() {
        let cases = cases();
        check_table::<PlantFmu>(&cases[0]);
        check_table::<AdaptiveFmu>(&cases[1]);
        check_table::<PidFmu>(&cases[2]);
        check_table::<LoopFmu>(&cases[3]);
        check_table::<AdaptiveFmu>(&cases[4]);
        check_table::<PidFmu>(&cases[5]);
    }

    #[test]
    fn dimensions_are_structural_parameters_and_clocks_are_clocks() {
        let mut arrays = 0;
        for case in cases() {
            let (root, _) = parse(&case.xml);
            let by_vr = variables(&root);
            for v in by_vr.values() {
                let id = format!("{}.{}", case.identifier, v.expect_attr("name"));
                for dimension in v.children_named("Dimension") {
                    let size = &by_vr[&dimension.expect_attr("valueReference").parse().unwrap()];
                    assert_eq!(size.name, "UInt64", "{id}");
                    assert_eq!(size.expect_attr("causality"), "structuralParameter", "{id}");
                    let start: u64 = size.expect_attr("start").parse().unwrap();
                    assert!(start > 0, "{id}: a dimension starts at 0");
                    assert_eq!(dimension.attr("start"), None, "{id}");
                }
                arrays += usize::from(v.children_named("Dimension").next().is_some());
                for clock in references(v.attr("clocks").unwrap_or("")) {
                    let clock = by_vr[&clock];
                    assert_eq!(clock.name, "Clock", "{id}");
                    assert_eq!(v.expect_attr("variability"), "discrete", "{id}");
                }
                if v.name == "Clock" {
                    let vr: ValueReference = v.expect_attr("valueReference").parse().unwrap();
                    assert_eq!(Some(vr), case.clock, "{id}");
                    assert_eq!(v.expect_attr("causality"), "input");
                    assert_eq!(v.expect_attr("intervalVariability"), "constant");
                    assert_eq!(v.expect_attr("intervalDecimal"), "0.0001");
                }
            }
        }
        // W in the plain and in the clocked adaptive controller.
        assert_eq!(arrays, 2);
    }

    /// What may be a known of an `Output` (§2.4.8: inputs, states, parameters, time, and a
    /// clocked variable's clock) or of an `InitialUnknown` (inputs, `initial="exact"`, time).
    fn check_structure(case: &Case, states: &[ValueReference]) {
        let (root, _) = parse(&case.xml);
        let by_vr = variables(&root);
        let structure = root.child("ModelStructure");
        let id = case.identifier;
        let listed = |name| -> Vec<(ValueReference, Vec<ValueReference>)> {
            structure
                .children_named(name)
                .map(|u| {
                    let vr = u.expect_attr("valueReference").parse().unwrap();
                    (vr, references(u.expect_attr("dependencies")))
                })
                .collect()
        };
        let causality_of = |vr: &ValueReference| by_vr[vr].attr("causality").unwrap_or("local");
        let outputs = listed("Output");
        let expected: Vec<ValueReference> = by_vr
            .iter()
            .filter(|(_, v)| v.attr("causality") == Some("output"))
            .map(|(vr, _)| *vr)
            .collect();
        let found: Vec<ValueReference> = outputs.iter().map(|(vr, _)| *vr).collect();
        assert_eq!(found, expected, "{id}: every output once, in order");
        for (vr, deps) in &outputs {
            for dep in deps {
                let known = matches!(
                    causality_of(dep),
                    "input" | "parameter" | "structuralParameter" | "independent"
                ) || states.contains(dep)
                    || Some(*dep) == case.clock;
                assert!(known, "{id}: output {vr} depends on {dep}, not a known");
            }
            let clocked = case.clocked.contains(vr);
            assert_eq!(
                case.clock.is_some_and(|c| deps.contains(&c)),
                clocked,
                "{id}: output {vr} lists its clock iff clocked"
            );
        }
        for (vr, deps) in listed("InitialUnknown") {
            assert!(!case.clocked.contains(&vr), "{id}: clocked {vr} at init");
            for dep in deps {
                let v = by_vr[&dep];
                let known = v.attr("causality") == Some("input")
                    || v.attr("initial") == Some("exact")
                    || v.attr("causality") == Some("independent");
                assert!(known, "{id}: initial unknown {vr} depends on {dep}");
            }
        }
    }

    #[test]
    fn model_structure_lists_known_dependencies_only() {
        let cases = cases();
        let states: Vec<ValueReference> = PlantFmu::CONTINUOUS_STATES
            .iter()
            .map(|s| s.state)
            .collect();
        check_structure(&cases[0], &states);
        for case in &cases[1..] {
            check_structure(case, &[]);
        }
    }

    #[test]
    fn the_plant_lists_its_derivatives_and_event_indicator_by_reference() {
        let (root, _) = parse(&model_description_xml_with_exchange::<PlantFmu>());
        let by_vr = variables(&root);
        let structure = root.child("ModelStructure");
        let derivatives: Vec<(&str, &str)> = structure
            .children_named("ContinuousStateDerivative")
            .map(|u| {
                (
                    u.expect_attr("valueReference"),
                    u.expect_attr("dependencies"),
                )
            })
            .collect();
        assert_eq!(derivatives.len(), PlantFmu::CONTINUOUS_STATES.len());
        for (state, (vr, deps)) in PlantFmu::CONTINUOUS_STATES.iter().zip(&derivatives) {
            assert_eq!(
                *vr,
                state.derivative.to_string(),
                "the state vector's order"
            );
            let mut expected = state.derivative_depends_on.to_vec();
            // d(t) puts time itself into der(v) (FMI 3.0.2 §2.4.8: then it is listed).
            if by_vr[&state.derivative].expect_attr("name") == "der(v)" {
                expected.push(TIME_VALUE_REFERENCE);
            }
            expected.sort_unstable();
            assert_eq!(references(deps), expected);
            let derivative = by_vr[&state.derivative];
            assert_eq!(
                derivative.expect_attr("derivative"),
                state.state.to_string()
            );
        }
        let indicators: Vec<ValueReference> = structure
            .children_named("EventIndicator")
            .map(|u| u.expect_attr("valueReference").parse().unwrap())
            .collect();
        assert_eq!(indicators, PlantFmu::EVENT_INDICATOR_VARIABLES);
        assert_eq!(indicators.len(), PlantFmu::EVENT_INDICATORS.len());
        for vr in indicators {
            assert_eq!(by_vr[&vr].name, "Float64");
            assert_eq!(by_vr[&vr].expect_attr("variability"), "continuous");
        }
    }

    #[test]
    fn documentation_lists_every_variable_time_arrays_and_clock() {
        let plain = documentation_html::<AdaptiveFmu>();
        let clocked = clocked_documentation_html::<AdaptiveFmu>();
        assert!(plain.contains(AdaptiveFmu::documentation()));
        assert!(clocked.contains(AdaptiveFmu::clocked_documentation()));
        assert!(plain.contains(&instantiation_token::<AdaptiveFmu>()));
        assert!(clocked.contains(&clocked_instantiation_token::<AdaptiveFmu>()));
        for html in [&plain, &clocked] {
            assert!(html.contains("<tr><td><code>time</code></td><td>1000</td>"));
            assert!(html.contains("<tr><td><code>W</code></td><td>36</td>"));
            assert!(html.contains("<td>structuralParameter</td>"));
            for v in AdaptiveFmu::variables() {
                let row = format!(
                    "<tr><td><code>{}</code></td><td>{}</td>",
                    v.name, v.value_reference
                );
                assert!(html.contains(&row), "{}", v.name);
            }
        }
        assert!(clocked.contains("<tr><td><code>sample</code></td><td>37</td>"));
        assert!(!plain.contains("<code>sample</code>"));
    }
}
