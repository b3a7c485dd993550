//! The parts of an FMU's `modelDescription.xml` a co-simulation master needs: the GUID, the
//! model identifier and the variables by name.

use quick_xml::DeError;
use serde::Deserialize;
use std::fmt;

/// The type element a `ScalarVariable` carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VariableType {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

impl fmt::Display for VariableType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Real => "Real",
            Self::Integer => "Integer",
            Self::Boolean => "Boolean",
            Self::String => "String",
            Self::Enumeration => "Enumeration",
        })
    }
}

/// One `ScalarVariable`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarVariable {
    pub name: String,
    pub value_reference: u32,
    /// As written; the standard's default is `local`.
    pub causality: String,
    pub variable_type: VariableType,
}

/// What the master reads from a `modelDescription.xml`.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    pub fmi_version: String,
    pub model_name: String,
    pub guid: String,
    /// `CoSimulation/@modelIdentifier`: the binary's file stem.
    pub model_identifier: String,
    pub variables: Vec<ScalarVariable>,
}

/// Why a `modelDescription.xml` was refused.
#[derive(Debug)]
pub enum DescriptionError {
    Xml(DeError),
    NotFmi2 {
        found: String,
    },
    NoCoSimulation,
    /// A GUID that cannot be passed to C.
    NulInGuid,
    /// A `ScalarVariable` with none (or more than one) of the five type elements.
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
            Self::NotFmi2 { found } => write!(f, "fmiVersion is `{found}`, expected `2.0`"),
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

// The serde mirror of the schema's parts we read; everything else is skipped.

#[derive(Deserialize)]
struct Root {
    #[serde(rename = "@fmiVersion")]
    fmi_version: String,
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

impl ModelDescription {
    /// Parses the text of a `modelDescription.xml`.
    pub fn parse(xml: &str) -> Result<Self, DescriptionError> {
        let root: Root = quick_xml::de::from_str(xml).map_err(DescriptionError::Xml)?;
        if root.fmi_version != "2.0" {
            return Err(DescriptionError::NotFmi2 {
                found: root.fmi_version,
            });
        }
        if root.guid.contains('\0') {
            return Err(DescriptionError::NulInGuid);
        }
        let co_simulation = root.co_simulation.ok_or(DescriptionError::NoCoSimulation)?;
        let mut variables = Vec::with_capacity(root.model_variables.variables.len());
        for v in root.model_variables.variables {
            let variable_type =
                v.variable_type()
                    .ok_or_else(|| DescriptionError::UntypedVariable {
                        name: v.name.clone(),
                    })?;
            if variables
                .iter()
                .any(|known: &ScalarVariable| known.name == v.name)
            {
                return Err(DescriptionError::DuplicateName { name: v.name });
            }
            variables.push(ScalarVariable {
                name: v.name,
                value_reference: v.value_reference,
                causality: v.causality.unwrap_or_else(|| "local".to_owned()),
                variable_type,
            });
        }
        Ok(Self {
            fmi_version: root.fmi_version,
            model_name: root.model_name,
            guid: root.guid,
            model_identifier: co_simulation.model_identifier,
            variables,
        })
    }

    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// Names of the variables with `causality="parameter"`, in the file's order.
    pub fn parameters(&self) -> impl Iterator<Item = &str> {
        self.variables
            .iter()
            .filter(|v| v.causality == "parameter")
            .map(|v| v.name.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hdd_servo_fmu::fmi::description::model_description_xml;
    use hdd_servo_fmu::fmi::model::{guid, Model};
    use hdd_servo_fmu::models::{adaptive::AdaptiveFmu, pid::PidFmu, plant::PlantFmu};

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
        let version = SMALL.replace(r#"fmiVersion="2.0""#, r#"fmiVersion="3.0""#);
        assert!(matches!(
            ModelDescription::parse(&version),
            Err(DescriptionError::NotFmi2 { found }) if found == "3.0"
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
}
