//! The units of the variable tables, defined for importers: each unit's `BaseUnit` (SI
//! exponents, with `factor` and `offset` where the unit is not coherent SI:
//! `value_SI = factor · value + offset`) and the `DisplayUnit`s that engineers of the field
//! read (`value_display = factor · value + offset`, FMI 2.0 §2.2.2 and FMI 3.0 §2.4.3).
//! A tool converts and displays every variable from these definitions; without them
//! `rpm` or `degC` is a bare name.

/// Exponents of the SI base units (and of the radian, which FMI lists as a base unit so
/// that `rad/s` and `1/s` differ).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Dims {
    /// Kilogram.
    pub kg: i8,
    /// Metre.
    pub m: i8,
    /// Second.
    pub s: i8,
    /// Ampere.
    pub a: i8,
    /// Kelvin.
    pub k: i8,
    /// Radian.
    pub rad: i8,
}

/// A display unit of a unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisplayUnit {
    /// Its name.
    pub name: &'static str,
    /// `value_display = factor · value + offset`.
    pub factor: f64,
    /// See `factor`.
    pub offset: f64,
}

/// A unit's definition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnitDef {
    /// The name the variables use.
    pub name: &'static str,
    /// SI exponents.
    pub dims: Dims,
    /// `value_SI = factor · value + offset`.
    pub factor: f64,
    /// See `factor`.
    pub offset: f64,
    /// Display units, the first the one variables of this unit are shown in.
    pub display: &'static [DisplayUnit],
}

const fn d(kg: i8, m: i8, s: i8, a: i8, k: i8, rad: i8) -> Dims {
    Dims {
        kg,
        m,
        s,
        a,
        k,
        rad,
    }
}

const fn si(name: &'static str, dims: Dims, display: &'static [DisplayUnit]) -> UnitDef {
    UnitDef {
        name,
        dims,
        factor: 1.0,
        offset: 0.0,
        display,
    }
}

const fn kilo(name: &'static str) -> DisplayUnit {
    DisplayUnit {
        name,
        factor: 1e-3,
        offset: 0.0,
    }
}

/// Every unit a variable table of the workspace uses.
pub const UNITS: &[UnitDef] = &[
    si("1", d(0, 0, 0, 0, 0, 0), &[]),
    si("-", d(0, 0, 0, 0, 0, 0), &[]),
    si("s", d(0, 0, 1, 0, 0, 0), &[]),
    si("1/s", d(0, 0, -1, 0, 0, 0), &[]),
    si("Hz", d(0, 0, -1, 0, 0, 0), &[]),
    si("m", d(0, 1, 0, 0, 0, 0), &[]),
    si("m/s", d(0, 1, -1, 0, 0, 0), &[]),
    si("m/s2", d(0, 1, -2, 0, 0, 0), &[]),
    si("kg", d(1, 0, 0, 0, 0, 0), &[kilo("t")]),
    si("kg/m", d(1, -1, 0, 0, 0, 0), &[]),
    si("kg/m3", d(1, -3, 0, 0, 0, 0), &[]),
    si("kg.m2", d(1, 2, 0, 0, 0, 0), &[]),
    si("N", d(1, 1, -2, 0, 0, 0), &[kilo("kN")]),
    si("N/m", d(1, 0, -2, 0, 0, 0), &[kilo("kN/m")]),
    si("N.m", d(1, 2, -2, 0, 0, 0), &[kilo("kN.m")]),
    si("J", d(1, 2, -2, 0, 0, 0), &[kilo("kJ")]),
    si("J/K", d(1, 2, -2, 0, -1, 0), &[kilo("kJ/K")]),
    si("W", d(1, 2, -3, 0, 0, 0), &[kilo("kW")]),
    si("W/K", d(1, 2, -3, 0, -1, 0), &[]),
    si("var", d(1, 2, -3, 0, 0, 0), &[kilo("kvar")]),
    si("A", d(0, 0, 0, 1, 0, 0), &[]),
    si("V", d(1, 2, -3, -1, 0, 0), &[]),
    si("ohm", d(1, 2, -3, -2, 0, 0), &[]),
    si("rad", d(0, 0, 0, 0, 0, 1), &[]),
    si("rad/s", d(0, 0, -1, 0, 0, 1), &[]),
    UnitDef {
        name: "deg",
        dims: d(0, 0, 0, 0, 0, 1),
        factor: std::f64::consts::PI / 180.0,
        offset: 0.0,
        display: &[],
    },
    UnitDef {
        name: "rpm",
        dims: d(0, 0, -1, 0, 0, 1),
        factor: std::f64::consts::PI / 30.0,
        offset: 0.0,
        display: &[],
    },
    UnitDef {
        name: "degC",
        dims: d(0, 0, 0, 0, 1, 0),
        factor: 1.0,
        offset: 273.15,
        display: &[],
    },
    UnitDef {
        name: "t/h",
        dims: d(1, 0, -1, 0, 0, 0),
        factor: 1000.0 / 3600.0,
        offset: 0.0,
        display: &[],
    },
];

/// The definition of a unit, if the table has it.
pub fn lookup(name: &str) -> Option<&'static UnitDef> {
    UNITS.iter().find(|u| u.name == name)
}

/// The display unit a variable of `unit` is shown in (none for coherent SI quantities
/// engineers read as they are).
pub fn display_unit(unit: &str) -> Option<&'static str> {
    lookup(unit).and_then(|u| u.display.first()).map(|d| d.name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique() {
        for (i, u) in UNITS.iter().enumerate() {
            assert!(UNITS[..i].iter().all(|w| w.name != u.name), "{}", u.name);
        }
    }
}
