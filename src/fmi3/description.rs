//! FMI 3.0 `modelDescription.xml` and `documentation/index.html`, generated from the same
//! variable table as the 2.0 files (FMI 3.0.2 §2.4, the schema `fmi3ModelDescription.xsd`).
//!
//! The metadata, units, log categories, default experiment, documentation page and the
//! serialiser are the 2.0 writers' own ([`crate::fmi::description`]); what differs is here:
//! typed variable elements (`Float64`, `Int32`, `UInt64`, `Boolean`, `Clock`), the independent
//! `time`, structural parameters and arrays, clocks, and a `ModelStructure` by value reference.

use crate::fmi::description::{
    causality_name, documentation_page, initial_name, join, start_value, to_xml, variability_name,
    xs_double, DefaultExperiment, DocumentationRow, Exchange, LogCategories, UnitDefinitions,
    AUTHOR, COPYRIGHT, GENERATION_TOOL, LICENSE, VERSION,
};
use crate::fmi::logging::Category;
use crate::fmi::model::{
    clocked_instantiation_token, instantiation_token, Access, ArrayVariable, Causality, Clocked,
    InputClock, Model, ModelExchange, ValueReference, Variability, Variable,
};
use crate::fmi3::TIME_VALUE_REFERENCE;
use serde::Serialize;
use std::borrow::Cow;

/// The 2.0 functions the shared variable descriptions name, and their 3.0 counterparts.
const FMI3_NAMES: [(&str, &str); 3] = [
    ("fmi2DoStep", "fmi3DoStep"),
    ("fmi2SetReal", "fmi3SetFloat64"),
    ("fmi2GetReal", "fmi3GetFloat64"),
];

/// A description shared with the 2.0 table in 3.0's words, so the 2.0 files keep theirs.
fn fmi3_wording(text: &'static str) -> Cow<'static, str> {
    FMI3_NAMES
        .iter()
        .fold(Cow::Borrowed(text), |text, (fmi2, fmi3)| {
            if text.contains(fmi2) {
                Cow::Owned(text.replace(fmi2, fmi3))
            } else {
                text
            }
        })
}

/// The independent variable's name and description.
const TIME_NAME: &str = "time";
const TIME_DESCRIPTION: &str = "Simulation time, the independent variable (read-only)";

#[derive(Serialize)]
#[serde(rename = "fmiModelDescription")]
struct FmiModelDescription {
    #[serde(rename = "@fmiVersion")]
    fmi_version: &'static str,
    #[serde(rename = "@modelName")]
    model_name: &'static str,
    #[serde(rename = "@instantiationToken")]
    instantiation_token: String,
    #[serde(rename = "@description")]
    description: &'static str,
    #[serde(rename = "@author")]
    author: &'static str,
    #[serde(rename = "@version")]
    version: &'static str,
    #[serde(rename = "@copyright")]
    copyright: &'static str,
    #[serde(rename = "@license")]
    license: &'static str,
    #[serde(rename = "@generationTool")]
    generation_tool: &'static str,
    #[serde(rename = "@variableNamingConvention")]
    variable_naming_convention: &'static str,
    #[serde(rename = "ModelExchange", skip_serializing_if = "Option::is_none")]
    model_exchange: Option<Interface>,
    #[serde(rename = "CoSimulation")]
    co_simulation: Interface,
    #[serde(
        rename = "UnitDefinitions",
        skip_serializing_if = "UnitDefinitions::is_empty"
    )]
    unit_definitions: UnitDefinitions,
    #[serde(rename = "LogCategories")]
    log_categories: LogCategories,
    #[serde(rename = "DefaultExperiment")]
    default_experiment: DefaultExperiment,
    #[serde(rename = "ModelVariables")]
    model_variables: ModelVariables,
    #[serde(rename = "ModelStructure")]
    model_structure: ModelStructure,
}

/// `<ModelExchange>` or `<CoSimulation>` (the schema's `fmi3InterfaceType`): the attributes
/// both have, then those of one only (`None` on the other).
#[derive(Serialize, Default, Clone)]
struct Interface {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: &'static str,
    #[serde(rename = "@needsExecutionTool")]
    needs_execution_tool: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess")]
    can_be_instantiated_only_once_per_process: bool,
    #[serde(rename = "@canGetAndSetFMUState")]
    can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUState")]
    can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivatives")]
    provides_directional_derivatives: bool,
    #[serde(rename = "@providesAdjointDerivatives")]
    provides_adjoint_derivatives: bool,
    /// Model Exchange: the models have no step events, `fmi3CompletedIntegratorStep` does nothing.
    #[serde(
        rename = "@needsCompletedIntegratorStep",
        skip_serializing_if = "Option::is_none"
    )]
    needs_completed_integrator_step: Option<bool>,
    #[serde(
        rename = "@canHandleVariableCommunicationStepSize",
        skip_serializing_if = "Option::is_none"
    )]
    can_handle_variable_communication_step_size: Option<bool>,
    #[serde(
        rename = "@maxOutputDerivativeOrder",
        skip_serializing_if = "Option::is_none"
    )]
    max_output_derivative_order: Option<u32>,
    #[serde(
        rename = "@providesIntermediateUpdate",
        skip_serializing_if = "Option::is_none"
    )]
    provides_intermediate_update: Option<bool>,
    #[serde(
        rename = "@mightReturnEarlyFromDoStep",
        skip_serializing_if = "Option::is_none"
    )]
    might_return_early_from_do_step: Option<bool>,
    #[serde(rename = "@hasEventMode", skip_serializing_if = "Option::is_none")]
    has_event_mode: Option<bool>,
}

#[derive(Serialize)]
struct ModelVariables {
    #[serde(rename = "$value")]
    variables: Vec<ModelVariable>,
}

/// One variable element, named after its type (the schema's `fmi3Variable` choice).
#[derive(Serialize)]
enum ModelVariable {
    Float64(VariableAttributes),
    Int32(VariableAttributes),
    UInt64(VariableAttributes),
    Boolean(VariableAttributes),
    Clock(VariableAttributes),
}

/// The attributes any of our variable elements may carry; the builders set only those the
/// element's type has.
#[derive(Serialize, Default)]
struct VariableAttributes {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "@valueReference")]
    value_reference: ValueReference,
    #[serde(rename = "@description")]
    description: Cow<'static, str>,
    #[serde(rename = "@causality")]
    causality: &'static str,
    #[serde(rename = "@variability")]
    variability: &'static str,
    /// The clocks of a clocked variable (FMI 3.0.2 §2.4.7.5).
    #[serde(rename = "@clocks", skip_serializing_if = "Option::is_none")]
    clocks: Option<String>,
    #[serde(rename = "@initial", skip_serializing_if = "Option::is_none")]
    initial: Option<&'static str>,
    #[serde(rename = "@unit", skip_serializing_if = "Option::is_none")]
    unit: Option<&'static str>,
    /// The value reference of the state this variable is the derivative of.
    #[serde(rename = "@derivative", skip_serializing_if = "Option::is_none")]
    derivative: Option<ValueReference>,
    /// One value, or an array's elements in row-major order.
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    start: Option<String>,
    #[serde(
        rename = "@intervalVariability",
        skip_serializing_if = "Option::is_none"
    )]
    interval_variability: Option<&'static str>,
    #[serde(rename = "@intervalDecimal", skip_serializing_if = "Option::is_none")]
    interval_decimal: Option<String>,
    #[serde(rename = "Dimension", skip_serializing_if = "Vec::is_empty")]
    dimensions: Vec<Dimension>,
}

/// An array's size in one dimension: the value of a structural parameter.
#[derive(Serialize)]
struct Dimension {
    #[serde(rename = "@valueReference")]
    value_reference: ValueReference,
}

/// `<ModelStructure>`, in the schema's element order; dependencies are value references.
#[derive(Serialize)]
struct ModelStructure {
    #[serde(rename = "Output", skip_serializing_if = "Vec::is_empty")]
    outputs: Vec<Unknown>,
    #[serde(
        rename = "ContinuousStateDerivative",
        skip_serializing_if = "Vec::is_empty"
    )]
    continuous_state_derivatives: Vec<Unknown>,
    #[serde(rename = "InitialUnknown", skip_serializing_if = "Vec::is_empty")]
    initial_unknowns: Vec<Unknown>,
    #[serde(rename = "EventIndicator", skip_serializing_if = "Vec::is_empty")]
    event_indicators: Vec<Unknown>,
}

#[derive(Serialize)]
struct Unknown {
    #[serde(rename = "@valueReference")]
    value_reference: ValueReference,
    /// Space-separated value references; `""` is "depends on nothing", absent would be "on
    /// every known".
    #[serde(rename = "@dependencies")]
    dependencies: String,
}

/// The clocked FMU's additions: its clock and the variables it clocks.
struct Clocking {
    clock: InputClock,
    clocked: &'static [ValueReference],
    /// [`Clocked::DISCRETE_VARIABLES`].
    discrete: &'static [ValueReference],
}

impl Clocking {
    fn of<M: Clocked>() -> Self {
        Self {
            clock: M::CLOCK,
            clocked: M::CLOCKED_VARIABLES,
            discrete: M::DISCRETE_VARIABLES,
        }
    }

    fn clocks(&self, vr: ValueReference) -> bool {
        self.clocked.contains(&vr)
    }
}

impl Fmu {
    /// The `variability` of variable `vr`, whose table says `declared`: `discrete` for what
    /// changes only at a clock's ticks (§2.4.7.4), clocked or not.
    fn variability(&self, vr: ValueReference, declared: Variability) -> &'static str {
        let ticked = self
            .clocking
            .as_ref()
            .is_some_and(|c| c.clocks(vr) || c.discrete.contains(&vr));
        if ticked {
            "discrete"
        } else {
            variability_name(declared)
        }
    }
}

/// Which FMU of a model is described: its name, text, token, interfaces and clock.
struct Fmu {
    identifier: &'static str,
    description: &'static str,
    token: String,
    exchange: Option<Exchange>,
    clocking: Option<Clocking>,
}

/// The 3.0 log categories: the 2.0 names, described in 3.0's terms (`loggingOn = fmi3True`
/// enables every category, §2.3.1).
fn log_categories() -> LogCategories {
    LogCategories::of(Category::ALL.map(|category| {
        let description = match category {
            Category::StatusWarning => "Calls that return fmi3Warning",
            Category::StatusDiscard => "Calls that return fmi3Discard",
            Category::StatusError => "Calls that return fmi3Error",
            Category::StatusFatal => "Calls that return fmi3Fatal",
            Category::Calls => "Every FMI function call on an instance",
            Category::All => "Everything",
        };
        (category.name(), description)
    }))
}

/// Whether the table row `vr` is one of `M`'s structural parameters (`UInt64` in 3.0).
fn is_structural<M: Model>(vr: ValueReference) -> bool {
    M::STRUCTURAL_PARAMETERS.contains(&vr)
}

/// The 3.0 `causality` of a table row.
fn causality_of<M: Model>(variable: &Variable<M>) -> &'static str {
    if is_structural::<M>(variable.value_reference) {
        "structuralParameter"
    } else {
        causality_name(variable.causality)
    }
}

/// The 3.0 types a table row may have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ElementType {
    Float64,
    Int32,
    UInt64,
    Boolean,
}

impl ElementType {
    /// The type of a table row: Integer is `UInt64` for a structural parameter.
    fn of<M: Model>(variable: &Variable<M>) -> Self {
        match variable.access {
            Access::Real { .. } => Self::Float64,
            Access::Integer { .. } if is_structural::<M>(variable.value_reference) => Self::UInt64,
            Access::Integer { .. } => Self::Int32,
            Access::Boolean { .. } => Self::Boolean,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::Float64 => "Float64",
            Self::Int32 => "Int32",
            Self::UInt64 => "UInt64",
            Self::Boolean => "Boolean",
        }
    }

    fn element(self, attributes: VariableAttributes) -> ModelVariable {
        match self {
            Self::Float64 => ModelVariable::Float64(attributes),
            Self::Int32 => ModelVariable::Int32(attributes),
            Self::UInt64 => ModelVariable::UInt64(attributes),
            Self::Boolean => ModelVariable::Boolean(attributes),
        }
    }
}

/// A table row as its 3.0 variable element.
fn table_variable<M: Model>(variable: &Variable<M>, model: &M, fmu: &Fmu) -> ModelVariable {
    let vr = variable.value_reference;
    let clock = fmu.clocking.as_ref().filter(|c| c.clocks(vr));
    let state = fmu.exchange.as_ref().and_then(|e| e.state_of(vr));
    let attributes = VariableAttributes {
        name: variable.name,
        value_reference: vr,
        description: fmi3_wording(variable.description),
        causality: causality_of(variable),
        variability: fmu.variability(vr, variable.variability),
        clocks: clock.map(|c| c.clock.value_reference.to_string()),
        initial: initial_name(variable.causality),
        unit: variable.unit,
        derivative: state.map(|s| s.state),
        start: start_value(variable, model),
        ..VariableAttributes::default()
    };
    ElementType::of(variable).element(attributes)
}

/// The current value of the Integer row `vr` of `model`, as an array size.
fn size_of<M: Model>(model: &M, vr: ValueReference) -> usize {
    M::variables()
        .iter()
        .find(|v| v.value_reference == vr)
        .and_then(|v| match v.access {
            Access::Integer { get, .. } => usize::try_from(get(model)).ok(),
            _ => None,
        })
        .unwrap_or(0)
}

/// An array's elements in row-major order, at the model's current sizes.
fn array_values<M: Model>(array: &ArrayVariable<M>, model: &M) -> Vec<f64> {
    let len = array
        .dimensions
        .iter()
        .map(|&vr| size_of(model, vr))
        .product();
    let mut values = vec![0.0; len];
    (array.get)(model, &mut values);
    values
}

/// An array as its `Float64` element with one `<Dimension>` per structural parameter.
fn array_variable<M: Model>(array: &ArrayVariable<M>, model: &M, fmu: &Fmu) -> ModelVariable {
    let wanted = matches!(array.causality, Causality::Parameter | Causality::Input);
    ModelVariable::Float64(VariableAttributes {
        name: array.name,
        value_reference: array.value_reference,
        description: fmi3_wording(array.description),
        causality: causality_name(array.causality),
        variability: fmu.variability(array.value_reference, array.variability),
        initial: initial_name(array.causality),
        unit: array.unit,
        start: wanted.then(|| join(array_values(array, model).into_iter().map(xs_double))),
        dimensions: array
            .dimensions
            .iter()
            .map(|&value_reference| Dimension { value_reference })
            .collect(),
        ..VariableAttributes::default()
    })
}

/// Every variable: `time`, the table's rows, the arrays, then the clock.
fn model_variables<M: Model>(fmu: &Fmu) -> Vec<ModelVariable> {
    let model = M::new();
    let time = ModelVariable::Float64(VariableAttributes {
        name: TIME_NAME,
        value_reference: TIME_VALUE_REFERENCE,
        description: TIME_DESCRIPTION.into(),
        causality: "independent",
        variability: "continuous",
        unit: Some("s"),
        ..VariableAttributes::default()
    });
    let clock = fmu.clocking.as_ref().map(|c| {
        ModelVariable::Clock(VariableAttributes {
            name: c.clock.name,
            value_reference: c.clock.value_reference,
            description: c.clock.description.into(),
            causality: "input",
            variability: "discrete",
            interval_variability: Some("constant"),
            interval_decimal: Some(xs_double(c.clock.interval)),
            ..VariableAttributes::default()
        })
    });
    std::iter::once(time)
        .chain(
            M::variables()
                .iter()
                .map(|v| table_variable(v, &model, fmu)),
        )
        .chain(M::arrays().iter().map(|a| array_variable(a, &model, fmu)))
        .chain(clock)
        .collect()
}

/// Value references sorted and without repeats, as a `dependencies` list.
fn dependency_list(vrs: impl IntoIterator<Item = ValueReference>) -> String {
    let mut vrs: Vec<ValueReference> = vrs.into_iter().collect();
    vrs.sort_unstable();
    vrs.dedup();
    join(vrs)
}

/// `<ModelStructure>`. `Output`: every output (rows, then arrays) with the inputs it depends on
/// directly, the states it depends on (Model Exchange) and, for a clocked output, its clock.
/// `ContinuousStateDerivative`: each state's derivative with its states and inputs.
/// `InitialUnknown`: every output that is not clocked and every state derivative, on the inputs
/// among those and (conservatively) every parameter, all `initial="exact"` and so known during
/// initialization. `EventIndicator`: each indicator's variable with the states it depends on.
/// Each of [`Model::TIME_DEPENDENT`] also lists `time`: §2.4.8 counts the independent variable
/// among the knowns, so an unknown that does not list it must not depend on it.
fn model_structure<M: Model>(fmu: &Fmu) -> ModelStructure {
    let exchange = fmu.exchange.as_ref();
    let time_of = |vr: ValueReference| {
        M::TIME_DEPENDENT
            .contains(&vr)
            .then_some(TIME_VALUE_REFERENCE)
    };
    let output_states = |vr| exchange.map_or(&[][..], |e| e.output_states(vr));
    let clock_of = |vr| {
        fmu.clocking
            .as_ref()
            .filter(|c| c.clocks(vr))
            .map(|c| c.clock.value_reference)
    };
    let is_input = |vr: &ValueReference| {
        M::variables()
            .iter()
            .any(|v| v.value_reference == *vr && v.causality == Causality::Input)
    };
    let parameters = || {
        M::variables()
            .iter()
            .filter(|v| v.causality == Causality::Parameter)
            .map(|v| v.value_reference)
    };
    let table_outputs = M::variables()
        .iter()
        .filter(|v| v.causality == Causality::Output);
    let array_outputs = M::arrays()
        .iter()
        .filter(|a| a.causality == Causality::Output);

    let outputs = table_outputs
        .clone()
        .map(|v| {
            let vr = v.value_reference;
            let deps = v
                .depends_on
                .iter()
                .chain(output_states(vr))
                .copied()
                .chain(clock_of(vr))
                .chain(time_of(vr));
            Unknown {
                value_reference: vr,
                dependencies: dependency_list(deps),
            }
        })
        .chain(array_outputs.clone().map(|a| {
            Unknown {
                value_reference: a.value_reference,
                dependencies: dependency_list(
                    a.depends_on
                        .iter()
                        .copied()
                        .chain(time_of(a.value_reference)),
                ),
            }
        }))
        .collect();

    let states = exchange.map_or(&[][..], |e| e.states);
    let continuous_state_derivatives = states
        .iter()
        .map(|s| Unknown {
            value_reference: s.derivative,
            dependencies: dependency_list(
                s.derivative_depends_on
                    .iter()
                    .copied()
                    .chain(time_of(s.derivative)),
            ),
        })
        .collect();

    let initial = |vr: ValueReference, direct: &[ValueReference]| Unknown {
        value_reference: vr,
        dependencies: dependency_list(
            direct
                .iter()
                .filter(|vr| is_input(vr))
                .copied()
                .chain(parameters())
                .chain(time_of(vr)),
        ),
    };
    let mut initial_unknowns: Vec<Unknown> = table_outputs
        .filter(|v| clock_of(v.value_reference).is_none())
        .map(|v| initial(v.value_reference, v.depends_on))
        .chain(
            array_outputs
                .filter(|a| clock_of(a.value_reference).is_none())
                .map(|a| initial(a.value_reference, a.depends_on)),
        )
        .chain(
            states
                .iter()
                .map(|s| initial(s.derivative, s.derivative_depends_on)),
        )
        .collect();
    initial_unknowns.sort_unstable_by_key(|u| u.value_reference);

    let event_indicators = exchange
        .map_or(&[][..], |e| e.event_indicator_variables)
        .iter()
        .map(|&vr| Unknown {
            value_reference: vr,
            dependencies: dependency_list(output_states(vr).iter().copied()),
        })
        .collect();

    ModelStructure {
        outputs,
        continuous_state_derivatives,
        initial_unknowns,
        event_indicators,
    }
}

/// `<ModelExchange>` (the plant's, with its analytic Jacobian) and `<CoSimulation>`.
fn capabilities(fmu: &Fmu) -> (Option<Interface>, Interface) {
    let common = Interface {
        model_identifier: fmu.identifier,
        can_get_and_set_fmu_state: true,
        can_serialize_fmu_state: true,
        provides_directional_derivatives: fmu.exchange.is_some(),
        ..Interface::default()
    };
    let exchange = fmu.exchange.as_ref().map(|_| Interface {
        needs_completed_integrator_step: Some(false),
        ..common.clone()
    });
    let co_simulation = Interface {
        can_handle_variable_communication_step_size: Some(true),
        max_output_derivative_order: Some(0),
        provides_intermediate_update: Some(false),
        // A clocked FMU's step that would pass a tick stops there when the importer allows
        // early return (`fmi3DoStep`'s `earlyReturn`), so the tick is handled in Event Mode.
        might_return_early_from_do_step: Some(fmu.clocking.is_some()),
        // FMI 3.0.2 §4.4: an FMU with clocks has Event Mode.
        has_event_mode: Some(fmu.clocking.is_some()),
        ..common
    };
    (exchange, co_simulation)
}

fn description<M: Model>(fmu: Fmu) -> FmiModelDescription {
    let used = |name: &str| {
        name == "s"
            || M::variables().iter().any(|v| v.unit == Some(name))
            || M::arrays().iter().any(|a| a.unit == Some(name))
    };
    let (model_exchange, co_simulation) = capabilities(&fmu);
    FmiModelDescription {
        fmi_version: "3.0",
        model_name: fmu.identifier,
        instantiation_token: fmu.token.clone(),
        description: fmu.description,
        author: AUTHOR,
        version: VERSION,
        copyright: COPYRIGHT,
        license: LICENSE,
        generation_tool: GENERATION_TOOL,
        variable_naming_convention: "flat",
        model_exchange,
        co_simulation,
        unit_definitions: UnitDefinitions::used(used),
        log_categories: log_categories(),
        default_experiment: DefaultExperiment::of::<M>(),
        model_variables: ModelVariables {
            variables: model_variables::<M>(&fmu),
        },
        model_structure: model_structure::<M>(&fmu),
    }
}

fn plain<M: Model>(exchange: Option<Exchange>) -> Fmu {
    Fmu {
        identifier: M::MODEL_IDENTIFIER,
        description: M::DESCRIPTION,
        token: instantiation_token::<M>(),
        exchange,
        clocking: None,
    }
}

fn clocked<M: Clocked>() -> Fmu {
    Fmu {
        identifier: M::CLOCKED_IDENTIFIER,
        description: M::CLOCKED_DESCRIPTION,
        token: clocked_instantiation_token::<M>(),
        exchange: None,
        clocking: Some(Clocking::of::<M>()),
    }
}

/// The FMI 3.0 `modelDescription.xml` of `M`'s plain Co-Simulation FMU; deterministic, so a
/// committed copy can be checked for freshness.
pub fn model_description_xml<M: Model>() -> String {
    to_xml(&description::<M>(plain::<M>(None)))
}

/// As [`model_description_xml`], for a model that also offers Model Exchange.
pub fn model_description_xml_with_exchange<M: ModelExchange>() -> String {
    to_xml(&description::<M>(plain::<M>(Some(Exchange::of::<M>()))))
}

/// The `modelDescription.xml` of `M`'s clocked FMU (Co-Simulation with Event Mode and an
/// input clock).
pub fn clocked_model_description_xml<M: Clocked>() -> String {
    to_xml(&description::<M>(clocked::<M>()))
}

/// The documentation's rows of an FMU: as its `ModelVariables` list them.
fn documentation_rows<M: Model>(fmu: &Fmu) -> Vec<DocumentationRow> {
    let model = M::new();
    let time = DocumentationRow {
        name: TIME_NAME,
        value_reference: TIME_VALUE_REFERENCE,
        causality: "independent",
        variability: "continuous",
        type_name: "Float64",
        unit: "s",
        start: "startTime".to_owned(),
        description: TIME_DESCRIPTION.into(),
    };
    let rows = M::variables().iter().map(|v| DocumentationRow {
        name: v.name,
        value_reference: v.value_reference,
        causality: causality_of(v),
        variability: fmu.variability(v.value_reference, v.variability),
        type_name: ElementType::of(v).name(),
        unit: v.unit.unwrap_or(""),
        start: start_value(v, &model).unwrap_or_else(|| "calculated".to_owned()),
        description: fmi3_wording(v.description),
    });
    let arrays = M::arrays().iter().map(|a| DocumentationRow {
        name: a.name,
        value_reference: a.value_reference,
        causality: causality_name(a.causality),
        variability: fmu.variability(a.value_reference, a.variability),
        type_name: "Float64 array",
        unit: a.unit.unwrap_or(""),
        start: "calculated".to_owned(),
        description: fmi3_wording(a.description),
    });
    let clock = fmu.clocking.as_ref().map(|c| DocumentationRow {
        name: c.clock.name,
        value_reference: c.clock.value_reference,
        causality: "input",
        variability: "discrete",
        type_name: "Clock",
        unit: "",
        start: format!("interval {} s", xs_double(c.clock.interval)),
        description: c.clock.description.into(),
    });
    std::iter::once(time)
        .chain(rows)
        .chain(arrays)
        .chain(clock)
        .collect()
}

/// The `documentation/index.html` of `M`'s plain FMI 3.0 FMU.
pub fn documentation_html<M: Model>() -> String {
    let fmu = plain::<M>(None);
    documentation_page(
        fmu.identifier,
        M::documentation(),
        documentation_rows::<M>(&fmu),
        &format!("instantiationToken {}", fmu.token),
    )
}

/// The `documentation/index.html` of `M`'s clocked FMU.
pub fn clocked_documentation_html<M: Clocked>() -> String {
    let fmu = clocked::<M>();
    documentation_page(
        fmu.identifier,
        M::clocked_documentation(),
        documentation_rows::<M>(&fmu),
        &format!("instantiationToken {}", fmu.token),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::adaptive::AdaptiveFmu;
    use crate::models::pid::PidFmu;
    use crate::models::plant::PlantFmu;
    use crate::models::servo_loop::LoopFmu;

    /// Every unknown of `structure` with its dependency list split into value references.
    fn unknowns(structure: &ModelStructure) -> Vec<(&'static str, ValueReference, Vec<u32>)> {
        let split = |u: &Unknown| {
            u.dependencies
                .split_whitespace()
                .map(|d| d.parse().unwrap())
                .collect()
        };
        [
            ("Output", &structure.outputs),
            (
                "ContinuousStateDerivative",
                &structure.continuous_state_derivatives,
            ),
            ("InitialUnknown", &structure.initial_unknowns),
        ]
        .into_iter()
        .flat_map(|(kind, list)| {
            list.iter()
                .map(move |u| (kind, u.value_reference, split(u)))
        })
        .collect()
    }

    /// `time` is listed exactly for the unknowns whose value moves when only the time does: a
    /// model started at 0 s and one started at 0.3 s (same parameters, inputs and states)
    /// read different values of those and the same of every other Real unknown.
    fn time_listed_where_time_alone_moves_the_value<M: Model>(fmu: &Fmu) {
        let at = |t| {
            let mut model = M::new();
            model.start_at(t);
            model
        };
        let (early, late) = (at(0.0), at(0.3));
        let mut moved = 0;
        for (kind, vr, dependencies) in unknowns(&model_structure::<M>(fmu)) {
            let lists_time = dependencies.contains(&TIME_VALUE_REFERENCE);
            let Some(variable) = M::variables().iter().find(|v| v.value_reference == vr) else {
                // The arrays (the weights W): only through the adaptation, a state.
                assert!(!lists_time, "{}: {kind} {vr} lists time", fmu.identifier);
                continue;
            };
            let Access::Real { get, .. } = variable.access else {
                panic!("{}: {kind} {} is not Real", fmu.identifier, variable.name);
            };
            let moves = get(&early) != get(&late);
            assert_eq!(
                lists_time,
                moves,
                "{}: {kind} {} ({} at 0 s, {} at 0.3 s) dependencies {dependencies:?}",
                fmu.identifier,
                variable.name,
                get(&early),
                get(&late)
            );
            moved += usize::from(moves);
        }
        assert!(moved > 0, "{}: nothing depends on time", fmu.identifier);
    }

    /// Every 3.0 file of every model: its XML and its documentation page.
    fn fmi3_files() -> Vec<(&'static str, String)> {
        vec![
            (
                "HddPlant.xml",
                model_description_xml_with_exchange::<PlantFmu>(),
            ),
            (
                "HddAdaptiveController.xml",
                model_description_xml::<AdaptiveFmu>(),
            ),
            (
                "HddAdaptiveControllerClocked.xml",
                clocked_model_description_xml::<AdaptiveFmu>(),
            ),
            ("HddPidController.xml", model_description_xml::<PidFmu>()),
            (
                "HddPidControllerClocked.xml",
                clocked_model_description_xml::<PidFmu>(),
            ),
            ("HddServoLoop.xml", model_description_xml::<LoopFmu>()),
            (
                "HddAdaptiveController.html",
                documentation_html::<AdaptiveFmu>(),
            ),
            (
                "HddAdaptiveControllerClocked.html",
                clocked_documentation_html::<AdaptiveFmu>(),
            ),
        ]
    }

    #[test]
    fn the_3_0_variable_descriptions_name_3_0_functions() {
        let u = AdaptiveFmu::variables()
            .iter()
            .find(|v| v.name == "u")
            .unwrap();
        assert!(u.description.contains("After fmi2DoStep(t, h)"));
        assert!(fmi3_wording(u.description).contains("After fmi3DoStep(t, h)"));
        for (name, text) in fmi3_files() {
            let in_xml = name.ends_with(".xml");
            // The page's rows, not its prose (the model's 2.0 documentation text).
            let rows = if in_xml {
                &text[..]
            } else {
                &text[text.find("<table").unwrap()..]
            };
            assert!(!rows.contains("fmi2"), "{name} names a 2.0 function");
        }
        let adaptive = &fmi3_files()[1].1;
        assert_eq!(adaptive.matches("fmi3DoStep(t, h)").count(), 2);
    }

    #[test]
    fn the_unknowns_that_depend_on_time_itself_list_it() {
        time_listed_where_time_alone_moves_the_value::<PlantFmu>(&plain::<PlantFmu>(Some(
            Exchange::of::<PlantFmu>(),
        )));
        time_listed_where_time_alone_moves_the_value::<AdaptiveFmu>(&plain::<AdaptiveFmu>(None));
        time_listed_where_time_alone_moves_the_value::<AdaptiveFmu>(&clocked::<AdaptiveFmu>());
        time_listed_where_time_alone_moves_the_value::<PidFmu>(&plain::<PidFmu>(None));
        time_listed_where_time_alone_moves_the_value::<PidFmu>(&clocked::<PidFmu>());
        time_listed_where_time_alone_moves_the_value::<LoopFmu>(&plain::<LoopFmu>(None));
    }
}
