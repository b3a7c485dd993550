//! The units the models' variables may use, with their SI base-unit exponents
//! (for `<UnitDefinitions>`).

/// A unit: its name and exponents of kg, m, s, rad.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Unit {
    pub name: &'static str,
    pub kg: i8,
    pub m: i8,
    pub s: i8,
    pub rad: i8,
}

const fn unit(name: &'static str, kg: i8, m: i8, s: i8, rad: i8) -> Unit {
    Unit {
        name,
        kg,
        m,
        s,
        rad,
    }
}

pub const UNITS: &[Unit] = &[
    unit("kg", 1, 0, 0, 0),
    unit("m", 0, 1, 0, 0),
    unit("m/s", 0, 1, -1, 0),
    unit("m/s2", 0, 1, -2, 0),
    unit("s", 0, 0, 1, 0),
    unit("1/s", 0, 0, -1, 0),
    unit("rad/s", 0, 0, -1, 1),
    unit("N", 1, 1, -2, 0),
    unit("N/m", 1, 0, -2, 0),
    unit("N/(m.s)", 1, 0, -3, 0),
    unit("N.s/m", 1, 0, -1, 0),
];

/// Looks a unit up by name.
pub fn find(name: &str) -> Option<&'static Unit> {
    UNITS.iter().find(|u| u.name == name)
}

/// The `BaseUnit` element of a unit definition, shared by `modelDescription.xml` and SSP
/// files (both name the exponents alike); zero exponents are the schemas' default and left out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct BaseUnitExponents {
    #[serde(rename = "@kg", skip_serializing_if = "Option::is_none")]
    kg: Option<i8>,
    #[serde(rename = "@m", skip_serializing_if = "Option::is_none")]
    m: Option<i8>,
    #[serde(rename = "@s", skip_serializing_if = "Option::is_none")]
    s: Option<i8>,
    #[serde(rename = "@rad", skip_serializing_if = "Option::is_none")]
    rad: Option<i8>,
}

impl From<&Unit> for BaseUnitExponents {
    fn from(u: &Unit) -> Self {
        let exponent = |e: i8| (e != 0).then_some(e);
        Self {
            kg: exponent(u.kg),
            m: exponent(u.m),
            s: exponent(u.s),
            rad: exponent(u.rad),
        }
    }
}
