//! The parts of an FMU's `modelDescription.xml` a co-simulation master needs, for FMI 2.0 and
//! FMI 3.0 alike: the GUID or instantiation token, the model identifier, the variables by name
//! and, for 3.0, the clocks and whether the FMU has Event Mode.

use quick_xml::DeError;
use serde::Deserialize;
use std::fmt;

/// The type of a variable: its type element (2.0 `ScalarVariable`) or its element (3.0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VariableType {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
    Float32,
    Float64,
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Binary,
    Clock,
}

impl fmt::Display for VariableType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self, f)
    }
}

/// One variable: a 2.0 `ScalarVariable` or a 3.0 variable element.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarVariable {
    pub name: String,
    pub value_reference: u32,
    /// As written; the standard's default is `local`.
    pub causality: String,
    pub variable_type: VariableType,
    /// A 3.0 clock's `intervalDecimal`, if it has one.
    pub interval: Option<f64>,
}

impl ScalarVariable {
    /// A parameter a master may give a start value: 3.0's structural parameters too.
    pub fn is_parameter(&self) -> bool {
        self.causality == "parameter" || self.is_structural()
    }

    /// A 3.0 structural parameter, settable only in Configuration Mode (FMI 3.0.2 §2.4.7.4).
    pub fn is_structural(&self) -> bool {
        self.causality == "structuralParameter"
    }
}

/// What the master reads from a `modelDescription.xml`.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    /// `2.0`, or `3.0`.
    pub fmi_version: String,
    pub model_name: String,
    /// The 2.0 `guid`, or the 3.0 `instantiationToken`: what instantiation must be given.
    pub guid: String,
    /// `CoSimulation/@modelIdentifier`: the binary's file stem.
    pub model_identifier: String,
    /// `CoSimulation/@hasEventMode` (3.0; never in 2.0).
    pub has_event_mode: bool,
    pub variables: Vec<ScalarVariable>,
}

/// Why a `modelDescription.xml` was refused.
#[derive(Debug)]
pub enum DescriptionError {
    Xml(DeError),
    /// An `fmiVersion` this master does not read (it reads `2.0` and `3.0`).
    UnsupportedVersion {
        found: String,
    },
    NoCoSimulation,
    /// A GUID that cannot be passed to C.
    NulInGuid,
    /// A 2.0 `ScalarVariable` with none (or more than one) of the five type elements.
    UntypedVariable {
        name: String,
    },
    DuplicateName {
        name: String,
    },
}

impl fmt::Display for DescriptionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Xml(e) => write!(f, "not a valid modelDescription: {e}"),
            Self::UnsupportedVersion { found } => {
                write!(f, "fmiVersion is `{found}`, expected `2.0` or `3.0`")
            }
            Self::NoCoSimulation => f.write_str("no CoSimulation element"),
            Self::NulInGuid => f.write_str("the guid holds a NUL character"),
            Self::UntypedVariable { name } => {
                write!(f, "variable `{name}` has not exactly one type element")
            }
            Self::DuplicateName { name } => write!(f, "variable name `{name}` appears twice"),
        }
    }
}

impl std::error::Error for DescriptionError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Xml(e) => Some(e),
            _ => None,
        }
    }
}

// The serde mirror of the schemas' parts we read; everything else is skipped.

/// The root's version alone, read first to pick the schema.
#[derive(Deserialize)]
struct Version {
    #[serde(rename = "@fmiVersion")]
    fmi_version: String,
}

#[derive(Deserialize)]
struct Root {
    #[serde(rename = "@modelName")]
    model_name: String,
    #[serde(rename = "@guid")]
    guid: String,
    #[serde(rename = "CoSimulation")]
    co_simulation: Option<CoSimulation>,
    #[serde(rename = "ModelVariables")]
    model_variables: ModelVariables,
}

#[derive(Deserialize)]
struct CoSimulation {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: String,
    #[serde(rename = "@hasEventMode", default)]
    has_event_mode: bool,
}

#[derive(Deserialize)]
struct ModelVariables {
    #[serde(rename = "ScalarVariable", default)]
    variables: Vec<Variable>,
}

/// A type element; its attributes (start, unit, …) are not needed here.
#[derive(Deserialize)]
struct TypeElement {}

#[derive(Deserialize)]
struct Variable {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@valueReference")]
    value_reference: u32,
    #[serde(rename = "@causality")]
    causality: Option<String>,
    #[serde(rename = "Real")]
    real: Option<TypeElement>,
    #[serde(rename = "Integer")]
    integer: Option<TypeElement>,
    #[serde(rename = "Boolean")]
    boolean: Option<TypeElement>,
    #[serde(rename = "String")]
    string: Option<TypeElement>,
    #[serde(rename = "Enumeration")]
    enumeration: Option<TypeElement>,
}

impl Variable {
    fn variable_type(&self) -> Option<VariableType> {
        let present = [
            (self.real.is_some(), VariableType::Real),
            (self.integer.is_some(), VariableType::Integer),
            (self.boolean.is_some(), VariableType::Boolean),
            (self.string.is_some(), VariableType::String),
            (self.enumeration.is_some(), VariableType::Enumeration),
        ];
        let mut types = present.iter().filter(|(is, _)| *is).map(|(_, t)| *t);
        match (types.next(), types.next()) {
            (Some(t), None) => Some(t),
            _ => None,
        }
    }
}

/// The FMI 3.0 root: the variables are elements named by their type.
#[derive(Deserialize)]
struct Root3 {
    #[serde(rename = "@modelName")]
    model_name: String,
    #[serde(rename = "@instantiationToken")]
    instantiation_token: String,
    #[serde(rename = "CoSimulation")]
    co_simulation: Option<CoSimulation>,
    #[serde(rename = "ModelVariables")]
    model_variables: ModelVariables3,
}

#[derive(Deserialize)]
struct ModelVariables3 {
    #[serde(rename = "$value", default)]
    variables: Vec<Element3>,
}

/// One 3.0 variable element (FMI 3.0.2 §2.4.7), by its type.
#[derive(Deserialize)]
enum Element3 {
    Float32(Variable3),
    Float64(Variable3),
    Int8(Variable3),
    UInt8(Variable3),
    Int16(Variable3),
    UInt16(Variable3),
    Int32(Variable3),
    UInt32(Variable3),
    Int64(Variable3),
    UInt64(Variable3),
    Boolean(Variable3),
    String(Variable3),
    Binary(Variable3),
    Enumeration(Variable3),
    Clock(Variable3),
}

#[derive(Deserialize)]
struct Variable3 {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@valueReference")]
    value_reference: u32,
    #[serde(rename = "@causality")]
    causality: Option<String>,
    #[serde(rename = "@intervalDecimal")]
    interval_decimal: Option<f64>,
}

impl Element3 {
    fn typed(self) -> (VariableType, Variable3) {
        use VariableType as T;
        match self {
            Self::Float32(v) => (T::Float32, v),
            Self::Float64(v) => (T::Float64, v),
            Self::Int8(v) => (T::Int8, v),
            Self::UInt8(v) => (T::UInt8, v),
            Self::Int16(v) => (T::Int16, v),
            Self::UInt16(v) => (T::UInt16, v),
            Self::Int32(v) => (T::Int32, v),
            Self::UInt32(v) => (T::UInt32, v),
            Self::Int64(v) => (T::Int64, v),
            Self::UInt64(v) => (T::UInt64, v),
            Self::Boolean(v) => (T::Boolean, v),
            Self::String(v) => (T::String, v),
            Self::Binary(v) => (T::Binary, v),
            Self::Enumeration(v) => (T::Enumeration, v),
            Self::Clock(v) => (T::Clock, v),
        }
    }
}

/// The variables in the file's order, each name once.
fn unique(
    variables: impl Iterator<Item = Result<ScalarVariable, DescriptionError>>,
) -> Result<Vec<ScalarVariable>, DescriptionError> {
    let mut unique: Vec<ScalarVariable> = Vec::new();
    for v in variables {
        let v = v?;
        if unique.iter().any(|known| known.name == v.name) {
            return Err(DescriptionError::DuplicateName { name: v.name });
        }
        unique.push(v);
    }
    Ok(unique)
}

impl ModelDescription {
    /// Parses the text of an FMI 2.0 or 3.0 `modelDescription.xml`.
    pub fn parse(xml: &str) -> Result<Self, DescriptionError> {
        let version: Version = quick_xml::de::from_str(xml).map_err(DescriptionError::Xml)?;
        let (model_name, guid, co_simulation, variables) = match version.fmi_version.as_str() {
            "2.0" => {
                let root: Root = quick_xml::de::from_str(xml).map_err(DescriptionError::Xml)?;
                let variables = unique(root.model_variables.variables.into_iter().map(|v| {
                    let variable_type =
                        v.variable_type()
                            .ok_or_else(|| DescriptionError::UntypedVariable {
                                name: v.name.clone(),
                            })?;
                    Ok(ScalarVariable {
                        name: v.name,
                        value_reference: v.value_reference,
                        causality: v.causality.unwrap_or_else(|| "local".to_owned()),
                        variable_type,
                        interval: None,
                    })
                }))?;
                (root.model_name, root.guid, root.co_simulation, variables)
            }
            "3.0" => {
                let root: Root3 = quick_xml::de::from_str(xml).map_err(DescriptionError::Xml)?;
                let variables = unique(root.model_variables.variables.into_iter().map(|e| {
                    let (variable_type, v) = e.typed();
                    Ok(ScalarVariable {
                        name: v.name,
                        value_reference: v.value_reference,
                        causality: v.causality.unwrap_or_else(|| "local".to_owned()),
                        variable_type,
                        interval: v.interval_decimal,
                    })
                }))?;
                let token = root.instantiation_token;
                (root.model_name, token, root.co_simulation, variables)
            }
            _ => {
                return Err(DescriptionError::UnsupportedVersion {
                    found: version.fmi_version,
                })
            }
        };
        if guid.contains('\0') {
            return Err(DescriptionError::NulInGuid);
        }
        let co_simulation = co_simulation.ok_or(DescriptionError::NoCoSimulation)?;
        Ok(Self {
            fmi_version: version.fmi_version,
            model_name,
            guid,
            model_identifier: co_simulation.model_identifier,
            has_event_mode: co_simulation.has_event_mode,
            variables,
        })
    }

    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// Names of the parameters (3.0's structural ones included), in the file's order.
    pub fn parameters(&self) -> impl Iterator<Item = &str> {
        self.variables
            .iter()
            .filter(|v| v.is_parameter())
            .map(|v| v.name.as_str())
    }

    /// The clocks (3.0), in the file's order.
    pub fn clocks(&self) -> impl Iterator<Item = &ScalarVariable> {
        self.variables
            .iter()
            .filter(|v| v.variable_type == VariableType::Clock)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hdd_servo_fmu::fmi::description::model_description_xml;
    use hdd_servo_fmu::fmi::model::{guid, Model};
    use hdd_servo_fmu::models::{adaptive::AdaptiveFmu, pid::PidFmu, plant::PlantFmu};
    use std::path::Path;

    /// A description written by hand, so the parser is not only checked against our generator.
    const SMALL: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<!-- a comment before the root -->
<fmiModelDescription fmiVersion="2.0" modelName="Small" guid="{1234}">
  <CoSimulation modelIdentifier="small_cs" canHandleVariableCommunicationStepSize="true"/>
  <LogCategories><Category name="logAll"/></LogCategories>
  <ModelVariables>
    <ScalarVariable name="gain" valueReference="7" causality="parameter" variability="fixed">
      <Real start="2.5" unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="n" valueReference="3" causality="output"><Integer/></ScalarVariable>
    <ScalarVariable name="flag" valueReference="3"><Boolean start="true"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="2"/></Outputs></ModelStructure>
</fmiModelDescription>
"#;

    #[test]
    fn a_hand_written_description_is_read() {
        let d = ModelDescription::parse(SMALL).unwrap();
        assert_eq!(d.guid, "{1234}");
        assert_eq!(d.model_name, "Small");
        assert_eq!(d.model_identifier, "small_cs");
        let expect = |name: &str, vr, causality: &str, t| ScalarVariable {
            name: name.to_owned(),
            value_reference: vr,
            causality: causality.to_owned(),
            variable_type: t,
            interval: None,
        };
        assert_eq!(
            d.variables,
            [
                expect("gain", 7, "parameter", VariableType::Real),
                expect("n", 3, "output", VariableType::Integer),
                expect("flag", 3, "local", VariableType::Boolean),
            ]
        );
        assert_eq!(d.parameters().collect::<Vec<_>>(), ["gain"]);
    }

    #[test]
    fn broken_descriptions_are_refused() {
        let version = SMALL.replace(r#"fmiVersion="2.0""#, r#"fmiVersion="1.0""#);
        assert!(matches!(
            ModelDescription::parse(&version),
            Err(DescriptionError::UnsupportedVersion { found }) if found == "1.0"
        ));
        // A 2.0 file claiming 3.0 has no instantiationToken.
        let version = SMALL.replace(r#"fmiVersion="2.0""#, r#"fmiVersion="3.0""#);
        assert!(matches!(
            ModelDescription::parse(&version),
            Err(DescriptionError::Xml(_))
        ));
        let me_only = SMALL.replace("CoSimulation", "ModelExchange");
        assert!(matches!(
            ModelDescription::parse(&me_only),
            Err(DescriptionError::NoCoSimulation)
        ));
        let untyped = SMALL.replace("<Integer/>", "");
        assert!(matches!(
            ModelDescription::parse(&untyped),
            Err(DescriptionError::UntypedVariable { name }) if name == "n"
        ));
        let twice = SMALL.replace(r#"name="flag""#, r#"name="gain""#);
        assert!(matches!(
            ModelDescription::parse(&twice),
            Err(DescriptionError::DuplicateName { name }) if name == "gain"
        ));
        assert!(matches!(
            ModelDescription::parse("<fmiModelDescription"),
            Err(DescriptionError::Xml(_))
        ));
    }

    #[test]
    fn our_generated_descriptions_are_read_back_with_every_variable() {
        fn check<M: Model>() {
            let xml = model_description_xml::<M>();
            let d = ModelDescription::parse(&xml).unwrap();
            assert_eq!(d.model_identifier, M::MODEL_IDENTIFIER);
            assert_eq!(d.guid, guid::<M>());
            // Counted independently of the parser: one element per variable.
            assert_eq!(d.variables.len(), xml.matches("<ScalarVariable ").count());
        }
        check::<PlantFmu>();
        check::<AdaptiveFmu>();
        check::<PidFmu>();
    }

    /// A 3.0 description written by hand: typed elements, a clock, a structural parameter.
    const SMALL3: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Small3" instantiationToken="{abcd}">
  <CoSimulation modelIdentifier="small3" hasEventMode="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <UInt64 name="n" valueReference="4" causality="structuralParameter" variability="fixed" start="3"/>
    <Float64 name="y" valueReference="5" causality="output" clocks="9">
      <Dimension valueReference="4"/>
    </Float64>
    <Int32 name="count" valueReference="6"/>
    <Clock name="tick" valueReference="9" causality="input" intervalVariability="constant" intervalDecimal="0.25"/>
  </ModelVariables>
  <ModelStructure><Output valueReference="5"/></ModelStructure>
</fmiModelDescription>
"#;

    #[test]
    fn a_hand_written_3_0_description_is_read_with_its_clock() {
        let d = ModelDescription::parse(SMALL3).unwrap();
        assert_eq!(
            (d.fmi_version.as_str(), d.guid.as_str(), d.has_event_mode),
            ("3.0", "{abcd}", true)
        );
        let types: Vec<_> = d.variables.iter().map(|v| v.variable_type).collect();
        assert_eq!(
            types,
            [
                VariableType::Float64,
                VariableType::UInt64,
                VariableType::Float64,
                VariableType::Int32,
                VariableType::Clock
            ]
        );
        assert_eq!(d.parameters().collect::<Vec<_>>(), ["n"]);
        assert!(d.variable("n").unwrap().is_structural());
        assert_eq!(d.variable("count").unwrap().causality, "local");
        let clocks: Vec<_> = d
            .clocks()
            .map(|c| (c.value_reference, c.interval))
            .collect();
        assert_eq!(clocks, [(9, Some(0.25))]);
        let twice = SMALL3.replace(r#"name="count""#, r#"name="y""#);
        assert!(matches!(
            ModelDescription::parse(&twice),
            Err(DescriptionError::DuplicateName { name }) if name == "y"
        ));
    }

    #[test]
    fn our_generated_3_0_descriptions_are_read_back_with_every_variable() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../modelDescription/fmi3");
        for (file, event_mode, clocks) in [
            ("HddPlant", false, 0),
            ("HddAdaptiveController", false, 0),
            ("HddPidController", false, 0),
            ("HddAdaptiveControllerClocked", true, 1),
            ("HddPidControllerClocked", true, 1),
        ] {
            let xml = std::fs::read_to_string(dir.join(format!("{file}.xml"))).unwrap();
            let d = ModelDescription::parse(&xml).unwrap();
            assert_eq!(d.model_identifier, file);
            assert_eq!(d.has_event_mode, event_mode, "{file}");
            assert_eq!(d.clocks().count(), clocks, "{file}");
            // Counted independently of the parser: one valueReference per variable in
            // <ModelVariables>, besides those of the <Dimension>s.
            let variables = xml.split("<ModelVariables>").nth(1).unwrap();
            let variables = variables.split("</ModelVariables>").next().unwrap();
            assert_eq!(
                d.variables.len(),
                variables.matches(" valueReference=").count()
                    - variables.matches("<Dimension ").count(),
                "{file}"
            );
        }
    }
}
