//! `modelDescription.xml` (FMI 2.0 and 3.0 Co-Simulation) written from the variable table.
//!
//! Rules followed (see `FMI-NOTES.md`): no empty lists; FMI 2 `ModelStructure` indices are
//! the 1-based positions in `ModelVariables`; every output lists its `dependencies`
//! explicitly (empty = no direct feedthrough); parameters `initial="exact"` with a start,
//! calculated outputs `initial="calculated"` without start, inputs a start and no `initial`.

use std::collections::BTreeSet;
use std::fmt::Write as _;

use crate::fmi2::LOG_CATEGORIES;
use crate::model::CoSimModel;
use crate::variable::{Access, Causality, Variable};

/// Value reference of the independent variable `time` (FMI 3 requires one; FMI 2 does not
/// declare it). The table's own value references start at 1.
pub const TIME_VR: u32 = 0;

/// Escapes a string for an XML attribute.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            '\n' | '\r' | '\t' => o.push(' '),
            c if (c as u32) < 0x20 => {}
            c => o.push(c),
        }
    }
    o
}

/// Formats a real so that it parses back to the same `f64` (Rust's shortest round-trip).
fn real(x: f64) -> String {
    format!("{x:?}")
}

fn units<M>(vars: &[Variable<M>]) -> BTreeSet<&'static str> {
    vars.iter()
        .filter_map(|v| match &v.access {
            Access::Real { unit, .. } if !unit.is_empty() => Some(*unit),
            _ => None,
        })
        .collect()
}

fn generation_tool() -> String {
    format!(
        "feeder fmu {} (hand-written FMI layer)",
        env!("CARGO_PKG_VERSION")
    )
}

fn unit_definitions(out: &mut String, units: &BTreeSet<&str>) {
    if units.is_empty() {
        return;
    }
    out.push_str("  <UnitDefinitions>\n");
    for u in units {
        let Some(def) = crate::units::lookup(u) else {
            let _ = writeln!(out, "    <Unit name=\"{}\"/>", escape(u));
            continue;
        };
        let _ = writeln!(out, "    <Unit name=\"{}\">", escape(u));
        let dm = def.dims;
        let mut base = String::new();
        for (name, e) in [
            ("kg", dm.kg),
            ("m", dm.m),
            ("s", dm.s),
            ("A", dm.a),
            ("K", dm.k),
            ("rad", dm.rad),
        ] {
            if e != 0 {
                let _ = write!(base, " {name}=\"{e}\"");
            }
        }
        if def.factor != 1.0 {
            let _ = write!(base, " factor=\"{}\"", real(def.factor));
        }
        if def.offset != 0.0 {
            let _ = write!(base, " offset=\"{}\"", real(def.offset));
        }
        let _ = writeln!(out, "      <BaseUnit{base}/>");
        for du in def.display {
            let mut a = format!(" name=\"{}\"", escape(du.name));
            if du.factor != 1.0 {
                let _ = write!(a, " factor=\"{}\"", real(du.factor));
            }
            if du.offset != 0.0 {
                let _ = write!(a, " offset=\"{}\"", real(du.offset));
            }
            let _ = writeln!(out, "      <DisplayUnit{a}/>");
        }
        out.push_str("    </Unit>\n");
    }
    out.push_str("  </UnitDefinitions>\n");
}

fn common_attrs<M>(v: &Variable<M>) -> String {
    let mut a = format!(
        "name=\"{}\" valueReference=\"{}\" description=\"{}\" causality=\"{}\" variability=\"{}\"",
        escape(v.name),
        v.vr,
        escape(&v.description),
        v.causality.as_str(),
        v.variability.as_str()
    );
    if let Some(i) = v.initial() {
        let _ = write!(a, " initial=\"{i}\"");
    }
    a
}

fn type_attrs<M>(v: &Variable<M>) -> String {
    let mut a = String::new();
    match v.access.clone() {
        Access::Real {
            start,
            unit,
            min,
            max,
            ..
        } => {
            if !unit.is_empty() {
                let _ = write!(a, " unit=\"{}\"", escape(unit));
            }
            if let Some(du) = crate::units::display_unit(unit) {
                let _ = write!(a, " displayUnit=\"{}\"", escape(du));
            }
            if let Some(x) = min {
                let _ = write!(a, " min=\"{}\"", real(x));
            }
            if let Some(x) = max {
                let _ = write!(a, " max=\"{}\"", real(x));
            }
            if let Some(x) = start {
                let _ = write!(a, " start=\"{}\"", real(x));
            }
        }
        Access::Integer {
            start, min, max, ..
        } => {
            if let Some(x) = min {
                let _ = write!(a, " min=\"{x}\"");
            }
            if let Some(x) = max {
                let _ = write!(a, " max=\"{x}\"");
            }
            if let Some(x) = start {
                let _ = write!(a, " start=\"{x}\"");
            }
        }
        Access::Boolean { start, .. } => {
            if let Some(x) = start {
                let _ = write!(a, " start=\"{x}\"");
            }
        }
    }
    a
}

/// FMI 2.0 Co-Simulation `modelDescription.xml` of model `M`.
pub fn model_description_fmi2<M: CoSimModel>() -> String {
    let info = M::INFO;
    let vars = M::variables();
    let mut o = String::new();
    o.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        o,
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"{id}\" guid=\"{guid}\" description=\"{d}\" \
         generationTool=\"{tool}\" variableNamingConvention=\"structured\" numberOfEventIndicators=\"0\">",
        id = info.model_identifier,
        guid = escape(info.guid),
        d = escape(info.description),
        tool = escape(&generation_tool())
    );
    let _ = writeln!(
        o,
        "  <CoSimulation modelIdentifier=\"{}\" needsExecutionTool=\"false\" \
         canHandleVariableCommunicationStepSize=\"true\" canInterpolateInputs=\"false\" \
         maxOutputDerivativeOrder=\"0\" canRunAsynchronuously=\"false\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"true\" \
         canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"{}\" \
         providesDirectionalDerivative=\"false\"/>",
        info.model_identifier,
        M::CAN_SERIALIZE_STATE
    );
    unit_definitions(&mut o, &units(&vars));
    o.push_str("  <LogCategories>\n");
    for (name, d) in LOG_CATEGORIES {
        let _ = writeln!(
            o,
            "    <Category name=\"{name}\" description=\"{}\"/>",
            escape(d)
        );
    }
    o.push_str("  </LogCategories>\n");
    let _ = writeln!(
        o,
        "  <DefaultExperiment startTime=\"0.0\" stopTime=\"{}\" stepSize=\"{}\"/>",
        real(info.default_stop_time_s),
        real(info.default_step_s)
    );
    o.push_str("  <ModelVariables>\n");
    for (i, v) in vars.iter().enumerate() {
        let elem = match &v.access {
            Access::Real { .. } => "Real",
            Access::Integer { .. } => "Integer",
            Access::Boolean { .. } => "Boolean",
        };
        let _ = writeln!(o, "    <!-- index {} -->", i + 1);
        let _ = writeln!(o, "    <ScalarVariable {}>", common_attrs(v));
        let _ = writeln!(o, "      <{elem}{}/>", type_attrs(v));
        o.push_str("    </ScalarVariable>\n");
    }
    o.push_str("  </ModelVariables>\n");
    // ModelStructure: 1-based positions.
    let pos = |vr: u32| vars.iter().position(|v| v.vr == vr).map(|p| p + 1);
    let outputs: Vec<(usize, &Variable<M>)> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, v)| (i + 1, v))
        .collect();
    let initial_unknowns: Vec<usize> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| {
            matches!(
                v.causality,
                Causality::Output | Causality::CalculatedParameter
            ) && v.initial() == Some("calculated")
        })
        .map(|(i, _)| i + 1)
        .collect();
    o.push_str("  <ModelStructure>\n");
    if !outputs.is_empty() {
        o.push_str("    <Outputs>\n");
        for (idx, v) in &outputs {
            let deps: Vec<String> = v
                .depends_on
                .iter()
                .filter_map(|&vr| pos(vr))
                .map(|p| p.to_string())
                .collect();
            let _ = writeln!(
                o,
                "      <Unknown index=\"{idx}\" dependencies=\"{}\"/>",
                deps.join(" ")
            );
        }
        o.push_str("    </Outputs>\n");
    }
    if !initial_unknowns.is_empty() {
        o.push_str("    <InitialUnknowns>\n");
        for idx in &initial_unknowns {
            // No `dependencies`: an initial value may depend on every parameter and input.
            let _ = writeln!(o, "      <Unknown index=\"{idx}\"/>");
        }
        o.push_str("    </InitialUnknowns>\n");
    }
    o.push_str("  </ModelStructure>\n");
    o.push_str("</fmiModelDescription>\n");
    o
}

/// FMI 3.0 Co-Simulation `modelDescription.xml` of model `M`. Adds the independent variable
/// `time` (value reference [`TIME_VR`]).
pub fn model_description_fmi3<M: CoSimModel>() -> String {
    let info = M::INFO;
    let vars = M::variables();
    let mut o = String::new();
    o.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        o,
        "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"{id}\" instantiationToken=\"{guid}\" \
         description=\"{d}\" generationTool=\"{tool}\" variableNamingConvention=\"structured\">",
        id = info.model_identifier,
        guid = escape(info.guid),
        d = escape(info.description),
        tool = escape(&generation_tool())
    );
    let _ = writeln!(
        o,
        "  <CoSimulation modelIdentifier=\"{}\" needsExecutionTool=\"false\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" canGetAndSetFMUState=\"true\" \
         canSerializeFMUState=\"{}\" providesDirectionalDerivatives=\"false\" \
         providesAdjointDerivatives=\"false\" providesPerElementDependencies=\"false\" \
         canHandleVariableCommunicationStepSize=\"true\" maxOutputDerivativeOrder=\"0\" \
         providesIntermediateUpdate=\"false\" canReturnEarlyAfterIntermediateUpdate=\"false\" \
         hasEventMode=\"false\" providesEvaluateDiscreteStates=\"false\"/>",
        info.model_identifier,
        M::CAN_SERIALIZE_STATE
    );
    unit_definitions(&mut o, &units(&vars));
    o.push_str("  <LogCategories>\n");
    for (name, d) in LOG_CATEGORIES {
        let _ = writeln!(
            o,
            "    <Category name=\"{name}\" description=\"{}\"/>",
            escape(d)
        );
    }
    o.push_str("  </LogCategories>\n");
    let _ = writeln!(
        o,
        "  <DefaultExperiment startTime=\"0.0\" stopTime=\"{}\" stepSize=\"{}\"/>",
        real(info.default_stop_time_s),
        real(info.default_step_s)
    );
    o.push_str("  <ModelVariables>\n");
    let _ = writeln!(
        o,
        "    <Float64 name=\"time\" valueReference=\"{TIME_VR}\" causality=\"independent\" \
         variability=\"continuous\" unit=\"s\" description=\"Simulation time\"/>"
    );
    for v in &vars {
        let elem = match &v.access {
            Access::Real { .. } => "Float64",
            Access::Integer { .. } => "Int32",
            Access::Boolean { .. } => "Boolean",
        };
        let _ = writeln!(o, "    <{elem} {}{}/>", common_attrs(v), type_attrs(v));
    }
    o.push_str("  </ModelVariables>\n");
    o.push_str("  <ModelStructure>\n");
    for v in vars.iter().filter(|v| v.causality == Causality::Output) {
        let deps: Vec<String> = v.depends_on.iter().map(|d| d.to_string()).collect();
        let _ = writeln!(
            o,
            "    <Output valueReference=\"{}\" dependencies=\"{}\"/>",
            v.vr,
            deps.join(" ")
        );
    }
    for v in vars.iter().filter(|v| {
        matches!(
            v.causality,
            Causality::Output | Causality::CalculatedParameter
        ) && v.initial() == Some("calculated")
    }) {
        let _ = writeln!(o, "    <InitialUnknown valueReference=\"{}\"/>", v.vr);
    }
    o.push_str("  </ModelStructure>\n");
    o.push_str("</fmiModelDescription>\n");
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::LoadSurrogate;

    fn attr<'a>(line: &'a str, name: &str) -> Option<&'a str> {
        let key = format!(" {name}=\"");
        let i = line.find(&key)? + key.len();
        let j = line[i..].find('"')?;
        Some(&line[i..i + j])
    }

    #[test]
    fn fmi2_description_follows_the_rules() {
        let x = model_description_fmi2::<LoadSurrogate>();
        let vars = LoadSurrogate::variables();
        assert!(x.contains(&format!("guid=\"{}\"", LoadSurrogate::INFO.guid)));
        // no empty lists
        for tag in [
            "Outputs",
            "InitialUnknowns",
            "Derivatives",
            "ModelVariables",
        ] {
            assert!(!x.contains(&format!("<{tag}/>")), "empty {tag}");
            assert!(
                !x.contains(&format!("<{tag}>\n    </{tag}>")),
                "empty {tag}"
            );
        }
        // ScalarVariables in table order; initial rules
        let sv: Vec<&str> = x
            .lines()
            .filter(|l| l.contains("<ScalarVariable "))
            .collect();
        assert_eq!(sv.len(), vars.len());
        for (line, v) in sv.iter().zip(&vars) {
            assert_eq!(attr(line, "name"), Some(v.name));
            assert_eq!(
                attr(line, "valueReference"),
                Some(v.vr.to_string().as_str())
            );
            match v.causality {
                Causality::Input => assert_eq!(attr(line, "initial"), None),
                Causality::Parameter => assert_eq!(attr(line, "initial"), Some("exact")),
                Causality::Output => assert_eq!(attr(line, "initial"), Some("calculated")),
                _ => {}
            }
        }
        // outputs: index = 1-based position, dependencies present, pointing at inputs
        let outs: Vec<&str> = x
            .lines()
            .skip_while(|l| !l.contains("<Outputs>"))
            .take_while(|l| !l.contains("</Outputs>"))
            .filter(|l| l.contains("<Unknown "))
            .collect();
        let n_out = vars
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .count();
        assert_eq!(outs.len(), n_out);
        for line in outs {
            let idx: usize = attr(line, "index").unwrap().parse().unwrap();
            let v = &vars[idx - 1];
            assert_eq!(v.causality, Causality::Output);
            let deps = attr(line, "dependencies").expect("explicit dependencies");
            let expect: Vec<String> = v
                .depends_on
                .iter()
                .map(|d| (vars.iter().position(|w| w.vr == *d).unwrap() + 1).to_string())
                .collect();
            assert_eq!(deps, expect.join(" "));
            for d in deps.split_whitespace() {
                let w = &vars[d.parse::<usize>().unwrap() - 1];
                assert_eq!(w.causality, Causality::Input);
            }
        }
        // every unit used is defined
        for u in units(&vars) {
            assert!(x.contains(&format!("<Unit name=\"{u}\">")), "{u}");
        }
    }

    #[test]
    fn fmi3_description_has_time_and_token() {
        let x = model_description_fmi3::<LoadSurrogate>();
        assert!(x.contains("fmiVersion=\"3.0\""));
        assert!(x.contains(&format!(
            "instantiationToken=\"{}\"",
            LoadSurrogate::INFO.guid
        )));
        assert!(x.contains("causality=\"independent\""));
        assert!(LoadSurrogate::variables().iter().all(|v| v.vr != TIME_VR));
    }

    #[test]
    fn fmi3_serialization_flag_follows_the_model() {
        use crate::models::DriveModel;
        assert!(model_description_fmi3::<DriveModel>().contains("canSerializeFMUState=\"true\""));
        assert!(
            model_description_fmi3::<LoadSurrogate>().contains("canSerializeFMUState=\"false\"")
        );
    }

    #[test]
    fn escaping() {
        assert_eq!(escape("a<b & \"c\"\n"), "a&lt;b &amp; &quot;c&quot; ");
    }

    #[test]
    fn value_references_are_unique() {
        let vars = LoadSurrogate::variables();
        let mut seen = std::collections::HashSet::new();
        assert!(vars.iter().all(|v| seen.insert(v.vr)));
    }
}
