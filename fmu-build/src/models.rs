//! The FMUs this workspace builds, as plain data the subcommands can loop over.

use hdd_servo_fmu::fmi::description::{
    documentation_html, model_description_xml, model_description_xml_with_exchange,
};
use hdd_servo_fmu::fmi::model::{
    clocked_instantiation_token, guid, instantiation_token, Clocked, Model, ModelExchange,
};
use hdd_servo_fmu::fmi3::description as fmi3;
use hdd_servo_fmu::models::{
    adaptive::AdaptiveFmu, pid::PidFmu, plant::PlantFmu, servo_loop::LoopFmu,
};
use std::path::PathBuf;

/// The FMI version an FMU is written for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Standard {
    Fmi2,
    Fmi3,
}

impl Standard {
    /// Where its committed `modelDescription.xml` copies live, relative to the root.
    pub fn description_dir(self) -> PathBuf {
        match self {
            Self::Fmi2 => PathBuf::from("modelDescription"),
            Self::Fmi3 => PathBuf::from("modelDescription/fmi3"),
        }
    }
}

/// One FMU: its identifier and the generators of what goes into its archive.
#[derive(Clone, Copy)]
pub struct FmuModel {
    pub identifier: &'static str,
    pub standard: Standard,
    /// The 2.0 `guid`, or the 3.0 `instantiationToken`.
    pub guid: fn() -> String,
    pub model_description: fn() -> String,
    pub documentation: fn() -> String,
}

fn describe<M: Model>() -> FmuModel {
    FmuModel {
        identifier: M::MODEL_IDENTIFIER,
        standard: Standard::Fmi2,
        guid: guid::<M>,
        model_description: model_description_xml::<M>,
        documentation: documentation_html::<M>,
    }
}

/// A model that also offers Model Exchange, in the same FMU.
fn describe_with_exchange<M: ModelExchange>() -> FmuModel {
    FmuModel {
        model_description: model_description_xml_with_exchange::<M>,
        ..describe::<M>()
    }
}

/// The plain FMI 3.0 FMU of a model (Co-Simulation without Event Mode).
fn describe_fmi3<M: Model>() -> FmuModel {
    FmuModel {
        identifier: M::MODEL_IDENTIFIER,
        standard: Standard::Fmi3,
        guid: instantiation_token::<M>,
        model_description: fmi3::model_description_xml::<M>,
        documentation: fmi3::documentation_html::<M>,
    }
}

/// The FMI 3.0 FMU of a model that also offers Model Exchange.
fn describe_fmi3_with_exchange<M: ModelExchange>() -> FmuModel {
    FmuModel {
        model_description: fmi3::model_description_xml_with_exchange::<M>,
        ..describe_fmi3::<M>()
    }
}

/// The clocked FMI 3.0 FMU of a sampled law (Co-Simulation with Event Mode and its clock).
fn describe_clocked<M: Clocked>() -> FmuModel {
    FmuModel {
        identifier: M::CLOCKED_IDENTIFIER,
        standard: Standard::Fmi3,
        guid: clocked_instantiation_token::<M>,
        model_description: fmi3::clocked_model_description_xml::<M>,
        documentation: fmi3::clocked_documentation_html::<M>,
    }
}

/// Every FMI 2.0 FMU, in the order they are built and reported.
pub fn all() -> [FmuModel; 4] {
    [
        describe_with_exchange::<PlantFmu>(),
        describe::<AdaptiveFmu>(),
        describe::<PidFmu>(),
        describe::<LoopFmu>(),
    ]
}

/// Every FMI 3.0 FMU: the plain ones, then the clocked controllers.
pub fn fmi3() -> Vec<FmuModel> {
    vec![
        describe_fmi3_with_exchange::<PlantFmu>(),
        describe_fmi3::<AdaptiveFmu>(),
        describe_fmi3::<PidFmu>(),
        describe_fmi3::<LoopFmu>(),
        describe_clocked::<AdaptiveFmu>(),
        describe_clocked::<PidFmu>(),
    ]
}
