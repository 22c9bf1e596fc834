//! The units of both FMUs' `modelDescription.xml` (FMI 2.0 and 3.0), read back as an importer
//! reads them, convert to SI as the physics says: each unit name is derived here from the SI
//! base units by composing named units (N = kg·m/s², J = N·m, W = J/s, V = W/A, Ω = V/A,
//! t = 1000 kg, h = 3600 s, rev = 2π rad, min = 60 s, ° = π/180 rad, °C = K + 273.15), a
//! route that shares nothing with the table the XML is written from.

use std::collections::BTreeMap;
use std::f64::consts::PI;

use fmu::models::{DriveModel, LoadSurrogate};
use fmu::xml::{model_description_fmi2, model_description_fmi3};

/// SI exponents (kg, m, s, A, K, rad), factor and offset: value_SI = factor·value + offset.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Si {
    e: [i32; 6],
    factor: f64,
    offset: f64,
}

const ONE: Si = Si {
    e: [0; 6],
    factor: 1.0,
    offset: 0.0,
};

fn base(i: usize) -> Si {
    let mut e = [0; 6];
    e[i] = 1;
    Si { e, ..ONE }
}

/// a · b^sign
fn mul(a: Si, b: Si, sign: i32) -> Si {
    let mut e = a.e;
    for (x, y) in e.iter_mut().zip(b.e) {
        *x += sign * y;
    }
    Si {
        e,
        factor: a.factor * b.factor.powi(sign),
        offset: 0.0,
    }
}

fn pow(a: Si, n: i32) -> Si {
    Si {
        e: a.e.map(|x| x * n),
        factor: a.factor.powi(n),
        offset: 0.0,
    }
}

fn scaled(a: Si, f: f64) -> Si {
    Si {
        factor: a.factor * f,
        ..a
    }
}

fn atom(name: &str) -> Si {
    let (kg, m, s, a, k, rad) = (base(0), base(1), base(2), base(3), base(4), base(5));
    let n = mul(mul(kg, m, 1), pow(s, 2), -1);
    let j = mul(n, m, 1);
    let w = mul(j, s, -1);
    let v = mul(w, a, -1);
    match name {
        "1" | "-" => ONE,
        "kg" => kg,
        "m" => m,
        "s" => s,
        "A" => a,
        "K" => k,
        "rad" => rad,
        "N" => n,
        "J" => j,
        "W" | "var" => w,
        "V" => v,
        "ohm" => mul(v, a, -1),
        "Hz" => pow(s, -1),
        "t" => scaled(kg, 1000.0),
        "h" => scaled(s, 3600.0),
        "min" => scaled(s, 60.0),
        "rev" => scaled(rad, 2.0 * PI),
        "deg" => scaled(rad, PI / 180.0),
        other => panic!("unit atom {other} has no SI derivation in this test"),
    }
}

/// "kg.m2", "m/s2", "J/K", "1/s", "rpm", "degC" → SI.
fn derive(unit: &str) -> Si {
    match unit {
        "rpm" => return mul(atom("rev"), atom("min"), -1),
        "degC" => {
            return Si {
                offset: 273.15,
                ..atom("K")
            };
        }
        _ => {}
    }
    let term = |t: &str| -> Si {
        t.split('.')
            .map(
                |f| match f.find(|c: char| c.is_ascii_digit()).filter(|&i| i > 0) {
                    Some(i) => pow(atom(&f[..i]), f[i..].parse().unwrap()),
                    None => atom(f),
                },
            )
            .fold(ONE, |a, b| mul(a, b, 1))
    };
    match unit.split_once('/') {
        Some((num, den)) => mul(term(num), term(den), -1),
        None => term(unit),
    }
}

type Units = BTreeMap<String, (Si, Vec<(String, f64, f64)>)>;

/// The `UnitDefinitions` of a model description as an importer reads them.
fn read_units(doc: &roxmltree::Document) -> Units {
    let f = |n: roxmltree::Node, a: &str, d: f64| -> f64 {
        n.attribute(a).map_or(d, |v| v.parse().expect(a))
    };
    doc.descendants()
        .filter(|n| n.has_tag_name("Unit"))
        .map(|u| {
            let name = u.attribute("name").unwrap().to_string();
            let b = u
                .children()
                .find(|c| c.has_tag_name("BaseUnit"))
                .unwrap_or_else(|| panic!("unit {name} has no BaseUnit"));
            let si = Si {
                e: ["kg", "m", "s", "A", "K", "rad"].map(|k| f(b, k, 0.0) as i32),
                factor: f(b, "factor", 1.0),
                offset: f(b, "offset", 0.0),
            };
            let display = u
                .children()
                .filter(|c| c.has_tag_name("DisplayUnit"))
                .map(|c| {
                    let dn = c.attribute("name").unwrap().to_string();
                    (dn, f(c, "factor", 1.0), f(c, "offset", 0.0))
                })
                .collect();
            (name, (si, display))
        })
        .collect()
}

fn check(xml: &str, what: &str) {
    let doc = roxmltree::Document::parse(xml).expect("modelDescription.xml parses");
    let units = read_units(&doc);
    assert!(!units.is_empty(), "{what}: no units");
    // every unit a variable uses is defined; its display unit is one of that unit's
    for v in doc.descendants().filter(|n| n.attribute("unit").is_some()) {
        let u = v.attribute("unit").unwrap();
        let def = units
            .get(u)
            .unwrap_or_else(|| panic!("{what}: unit {u} used but not defined"));
        if let Some(du) = v.attribute("displayUnit") {
            assert!(
                def.1.iter().any(|d| d.0 == du),
                "{what}: display unit {du} is not one of {u}'s"
            );
        }
    }
    for (name, (si, display)) in &units {
        let want = derive(name);
        assert_eq!(si.e, want.e, "{what}: {name} exponents");
        // 1e-12 relative: the XML writes shortest round-trip reals
        assert!(
            (si.factor - want.factor).abs() <= 1e-12 * want.factor.abs(),
            "{what}: {name} factor {} vs {}",
            si.factor,
            want.factor
        );
        assert!(
            (si.offset - want.offset).abs() <= 1e-9,
            "{what}: {name} offset"
        );
        // each display unit is the kilo-multiple (or tonne) of the same SI quantity
        for (du, factor, offset) in display {
            let shown = if du == "t" {
                atom("t")
            } else {
                let rest = du
                    .strip_prefix('k')
                    .expect("display units are kilo-multiples");
                scaled(derive(rest), 1000.0)
            };
            assert_eq!(shown.e, want.e, "{what}: {du} is not a multiple of {name}");
            // value_display = factor · value
            let f_expect = want.factor / shown.factor;
            assert!(
                (factor - f_expect).abs() <= 1e-12 * f_expect,
                "{what}: {du} factor {factor} vs {f_expect}"
            );
            assert_eq!(*offset, 0.0, "{what}: {du} offset");
        }
    }
}

#[test]
fn every_unit_of_both_fmus_converts_to_si() {
    check(&model_description_fmi2::<DriveModel>(), "FeederDrive 2.0");
    check(&model_description_fmi3::<DriveModel>(), "FeederDrive 3.0");
    check(
        &model_description_fmi2::<LoadSurrogate>(),
        "FeederLoadSurrogate 2.0",
    );
    check(
        &model_description_fmi3::<LoadSurrogate>(),
        "FeederLoadSurrogate 3.0",
    );
}

#[test]
fn the_derivation_itself_is_right() {
    // 1500 rpm is 157.08 rad/s, 20 °C is 293.15 K, 400 t/h is 111.1 kg/s, 1 Ω = 1 V/A
    let rpm = derive("rpm");
    assert!((rpm.factor * 1500.0 - 157.079_632_679).abs() < 1e-6);
    assert_eq!(rpm.e, [0, 0, -1, 0, 0, 1]);
    let c = derive("degC");
    assert!((c.factor * 20.0 + c.offset - 293.15).abs() < 1e-12);
    assert!((derive("t/h").factor * 400.0 - 111.111_111_111).abs() < 1e-6);
    assert_eq!(derive("ohm").e, [1, 2, -3, -2, 0, 0]);
    assert_eq!(derive("kg.m2").e, [1, 2, 0, 0, 0, 0]);
    assert_eq!(derive("J/K").e, [1, 2, -2, 0, -1, 0]);
}
