//! The FMUs this workspace builds, as plain data the subcommands can loop over.

use hdd_servo_fmu::fmi::description::{
    documentation_html, model_description_xml, model_description_xml_with_exchange,
};
use hdd_servo_fmu::fmi::model::{guid, Model, ModelExchange};
use hdd_servo_fmu::models::{
    adaptive::AdaptiveFmu, pid::PidFmu, plant::PlantFmu, servo_loop::LoopFmu,
};

/// One FMU: its identifier and the generators of what goes into its archive.
#[derive(Clone, Copy)]
pub struct FmuModel {
    pub identifier: &'static str,
    pub guid: fn() -> String,
    pub model_description: fn() -> String,
    pub documentation: fn() -> String,
}

fn describe<M: Model>() -> FmuModel {
    FmuModel {
        identifier: M::MODEL_IDENTIFIER,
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

/// Every FMU, in the order they are built and reported.
pub fn all() -> [FmuModel; 4] {
    [
        describe_with_exchange::<PlantFmu>(),
        describe::<AdaptiveFmu>(),
        describe::<PidFmu>(),
        describe::<LoopFmu>(),
    ]
}
