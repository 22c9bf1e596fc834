//! System Structure and Parameterization (SSP 1.0) packages of coupled FMUs: one `.ssp` zip
//! with `SystemStructure.ssd` (the components, their connectors with units, the connections
//! between them and the default parameter binding), the FMUs under `resources/` and one
//! parameter set (`.ssv`) per configuration.
//!
//! The connectors and the parameter values are checked against the components' variable
//! tables before anything is written: a connector names a variable of the right causality,
//! the two ends of a connection have the same unit, and every parameter value names a
//! variable an importer may set before initialization (a parameter, or an input with a
//! start value) and lies inside its bounds.
//!
//! What the files follow: SSP 1.0 (Modelica Association, 2019) as fmpy 0.3 reads and validates
//! it (`fmpy.ssp.ssd.read_ssd`, `read_ssv` against the schemas fmpy ships); parameter names in
//! a system-level binding are `<component>.<variable>` (SSP 1.0 §5.3.1).

use std::io::Write as _;
use std::path::{Path, PathBuf};

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, Event};

use crate::Error;
use crate::model::CoSimModel;
use crate::package::part_path;
use crate::units;
use crate::variable::{Access, Causality};

const NS_SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
const NS_SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
const NS_SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";

/// One variable of a component's table, as far as the SSP needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct VarInfo {
    /// Variable name.
    pub name: String,
    /// Causality.
    pub causality: Causality,
    /// A real (`Real` / `Float64`): the only type the parameter sets carry.
    pub real: bool,
    /// Unit (empty: dimensionless or not a real).
    pub unit: String,
    /// Whether the variable has a start value (inputs settable before initialization).
    pub has_start: bool,
    /// Bounds of a real.
    pub min: Option<f64>,
    /// See `min`.
    pub max: Option<f64>,
}

/// A connector of a component: one of its inputs or outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Connector {
    /// Variable name.
    pub name: String,
    /// Direction: the variable's causality, `Input` or `Output`.
    pub kind: Causality,
    /// Unit of the variable.
    pub unit: String,
}

/// One FMU in the system.
#[derive(Debug, Clone)]
pub struct Component {
    /// Element name (parameter names start with it).
    pub name: &'static str,
    /// The `.fmu` file to pack; it is stored as `resources/<file name>`.
    pub archive: PathBuf,
    /// Its connectors.
    pub connectors: Vec<Connector>,
    /// Its whole variable table (for the checks).
    pub variables: Vec<VarInfo>,
}

impl Component {
    /// Component `name` of model `M` packed from `archive`, with the connectors `connectors`
    /// (inputs and outputs of `M`'s variable table).
    pub fn of<M: CoSimModel>(
        name: &'static str,
        archive: PathBuf,
        connectors: &[&str],
    ) -> Result<Self, Error> {
        let variables: Vec<VarInfo> = M::variables()
            .into_iter()
            .map(|v| {
                let (real, unit, has_start, min, max) = match &v.access {
                    Access::Real {
                        unit,
                        start,
                        min,
                        max,
                        ..
                    } => (true, *unit, start.is_some(), *min, *max),
                    Access::Integer { start, .. } => (false, "", start.is_some(), None, None),
                    Access::Boolean { start, .. } => (false, "", start.is_some(), None, None),
                };
                VarInfo {
                    name: v.name.to_string(),
                    causality: v.causality,
                    real,
                    unit: unit.to_string(),
                    has_start,
                    min,
                    max,
                }
            })
            .collect();
        Self::from_table(name, archive, variables, connectors)
    }

    /// Component `name` packed from the FMI 2.0 `archive`, its variable table read from the
    /// archive's `modelDescription.xml` (for models whose table this crate cannot see).
    pub fn from_archive(
        name: &'static str,
        archive: PathBuf,
        connectors: &[&str],
    ) -> Result<Self, Error> {
        let variables = archive_variables(&archive)?;
        Self::from_table(name, archive, variables, connectors)
    }

    /// As [`Component::of`] from an explicit variable table.
    pub fn from_table(
        name: &'static str,
        archive: PathBuf,
        variables: Vec<VarInfo>,
        connectors: &[&str],
    ) -> Result<Self, Error> {
        let connectors = connectors
            .iter()
            .map(|c| {
                let v = variables.iter().find(|v| v.name == *c).ok_or_else(|| {
                    Error::Table(format!("SSP component {name}: no variable {c:?}"))
                })?;
                let kind = match v.causality {
                    k @ (Causality::Input | Causality::Output) => k,
                    other => {
                        return Err(Error::Table(format!(
                            "SSP component {name}: {c} is a {} variable, not an input or output",
                            other.as_str()
                        )));
                    }
                };
                Ok(Connector {
                    name: v.name.clone(),
                    kind,
                    unit: v.unit.clone(),
                })
            })
            .collect::<Result<Vec<_>, Error>>()?;
        Ok(Component {
            name,
            archive,
            connectors,
            variables,
        })
    }

    fn source(&self) -> String {
        let file = self
            .archive
            .file_name()
            .unwrap_or_default()
            .to_string_lossy();
        format!("resources/{file}")
    }
}

/// The variable table of an FMI 2.0 archive (`ModelVariables` of its `modelDescription.xml`).
pub fn archive_variables(archive: &Path) -> Result<Vec<VarInfo>, Error> {
    let bad = |m: String| Error::Package(format!("{}: {m}", archive.display()));
    let mut zip = crate::package::open_archive(archive)?;
    let mut text = String::new();
    std::io::Read::read_to_string(
        &mut zip
            .by_name("modelDescription.xml")
            .map_err(|e| bad(format!("modelDescription.xml: {e}")))?,
        &mut text,
    )
    .map_err(|e| bad(format!("modelDescription.xml: {e}")))?;
    let doc = roxmltree::Document::parse(&text).map_err(|e| bad(e.to_string()))?;
    let num = |n: roxmltree::Node, a: &str| -> Result<Option<f64>, Error> {
        n.attribute(a)
            .map(|v| {
                v.trim()
                    .parse::<f64>()
                    .map_err(|e| bad(format!("{a}={v:?}: {e}")))
            })
            .transpose()
    };
    let mut out = Vec::new();
    for v in doc
        .descendants()
        .filter(|n| n.has_tag_name("ScalarVariable"))
    {
        let name = v.attribute("name").unwrap_or_default().to_string();
        let causality = match v.attribute("causality").unwrap_or("local") {
            "parameter" => Causality::Parameter,
            "calculatedParameter" => Causality::CalculatedParameter,
            "input" => Causality::Input,
            "output" => Causality::Output,
            _ => Causality::Local,
        };
        let Some(ty) = v.children().find(|c| c.is_element()) else {
            return Err(bad(format!("variable {name} has no type element")));
        };
        let real = ty.has_tag_name("Real");
        let unit = if real {
            ty.attribute("unit").unwrap_or_default().to_string()
        } else {
            String::new()
        };
        out.push(VarInfo {
            name,
            causality,
            real,
            unit,
            has_start: ty.attribute("start").is_some(),
            min: if real { num(ty, "min")? } else { None },
            max: if real { num(ty, "max")? } else { None },
        });
    }
    Ok(out)
}

/// A connection from an output connector to an input connector.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Connection {
    /// (element, connector) of the output.
    pub from: (&'static str, &'static str),
    /// (element, connector) of the input.
    pub to: (&'static str, &'static str),
}

/// One parameter value: `<component>.<variable>`.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    /// Component name.
    pub component: &'static str,
    /// Variable name.
    pub variable: &'static str,
    /// Value in the variable's unit.
    pub value: f64,
}

/// A parameter set: one `.ssv` file.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterSet {
    /// Its name; the file is `resources/<name>.ssv`.
    pub name: String,
    /// What configuration it is (written as an XML comment heading the file).
    pub description: String,
    /// The values.
    pub parameters: Vec<Parameter>,
}

/// The system of one package.
#[derive(Debug, Clone)]
pub struct System {
    /// System (and package) name.
    pub name: &'static str,
    /// One-line description.
    pub description: String,
    /// The FMUs.
    pub components: Vec<Component>,
    /// Output → input connections.
    pub connections: Vec<Connection>,
    /// Parameter sets; the first is bound as the system's default.
    pub parameter_sets: Vec<ParameterSet>,
    /// `DefaultExperiment` stop time [s].
    pub stop_time_s: f64,
}

impl System {
    fn component(&self, name: &str) -> Result<&Component, Error> {
        self.components
            .iter()
            .find(|c| c.name == name)
            .ok_or_else(|| Error::Table(format!("SSP {}: no component {name:?}", self.name)))
    }

    fn connector(&self, (el, con): (&str, &str), kind: Causality) -> Result<&Connector, Error> {
        self.component(el)?
            .connectors
            .iter()
            .find(|c| c.name == con && c.kind == kind)
            .ok_or_else(|| {
                Error::Table(format!(
                    "SSP {}: {el} has no {} connector {con:?}",
                    self.name,
                    kind.as_str()
                ))
            })
    }

    /// Checks connections and parameter values against the variable tables (see the module
    /// documentation).
    pub fn check(&self) -> Result<(), Error> {
        if self.parameter_sets.is_empty() {
            return Err(Error::Table(format!("SSP {}: no parameter set", self.name)));
        }
        for (i, c) in self.components.iter().enumerate() {
            if self.components[..i].iter().any(|d| d.name == c.name) {
                return Err(Error::Table(format!(
                    "SSP {}: component {} twice",
                    self.name, c.name
                )));
            }
        }
        for c in &self.connections {
            let a = self.connector(c.from, Causality::Output)?;
            let b = self.connector(c.to, Causality::Input)?;
            if a.unit != b.unit {
                return Err(Error::Table(format!(
                    "SSP {}: {}.{} [{}] connected to {}.{} [{}]: units differ",
                    self.name, c.from.0, c.from.1, a.unit, c.to.0, c.to.1, b.unit
                )));
            }
        }
        // every input connector is driven (an undriven one would be set to 0 by importers
        // that hold connector values)
        for comp in &self.components {
            for con in comp
                .connectors
                .iter()
                .filter(|c| c.kind == Causality::Input)
            {
                let n = self
                    .connections
                    .iter()
                    .filter(|c| c.to.0 == comp.name && c.to.1 == con.name)
                    .count();
                if n != 1 {
                    return Err(Error::Table(format!(
                        "SSP {}: input {}.{} has {n} connections (one needed)",
                        self.name, comp.name, con.name
                    )));
                }
            }
        }
        for set in &self.parameter_sets {
            for p in &set.parameters {
                let comp = self.component(p.component)?;
                let v = comp
                    .variables
                    .iter()
                    .find(|v| v.name == p.variable)
                    .ok_or_else(|| {
                        Error::Table(format!(
                            "SSP parameter set {}: {} has no variable {:?}",
                            set.name, p.component, p.variable
                        ))
                    })?;
                let settable = v.real
                    && (v.causality == Causality::Parameter
                        || (v.causality == Causality::Input && v.has_start));
                if !settable {
                    return Err(Error::Table(format!(
                        "SSP parameter set {}: {}.{} is a {} variable, not a real settable \
                         before initialization",
                        set.name,
                        p.component,
                        p.variable,
                        v.causality.as_str()
                    )));
                }
                if comp
                    .connectors
                    .iter()
                    .any(|c| c.name == p.variable && c.kind == Causality::Input)
                {
                    return Err(Error::Table(format!(
                        "SSP parameter set {}: {}.{} is a connected input, its value comes \
                         from the connection",
                        set.name, p.component, p.variable
                    )));
                }
                let out_of_range = !p.value.is_finite()
                    || v.min.is_some_and(|m| p.value < m)
                    || v.max.is_some_and(|m| p.value > m);
                if out_of_range {
                    return Err(Error::Parameter {
                        name: format!(
                            "{}.{} (parameter set {})",
                            p.component, p.variable, set.name
                        ),
                        msg: format!(
                            "{} outside [{}, {}]",
                            p.value,
                            v.min.map_or("-inf".into(), |m| m.to_string()),
                            v.max.map_or("inf".into(), |m| m.to_string())
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    fn units(&self) -> Vec<&str> {
        self.components
            .iter()
            .flat_map(|c| c.connectors.iter().map(|k| k.unit.as_str()))
            .collect()
    }
}

fn xml_err(e: std::io::Error) -> Error {
    Error::Package(format!("SSP XML: {e}"))
}

fn real(x: f64) -> String {
    format!("{x:?}")
}

fn base_unit_attrs(def: &units::UnitDef) -> Vec<(&'static str, String)> {
    let d = def.dims;
    let mut a = Vec::new();
    for (k, e) in [
        ("kg", d.kg),
        ("m", d.m),
        ("s", d.s),
        ("A", d.a),
        ("K", d.k),
        ("rad", d.rad),
    ] {
        if e != 0 {
            a.push((k, e.to_string()));
        }
    }
    if def.factor != 1.0 {
        a.push(("factor", real(def.factor)));
    }
    if def.offset != 0.0 {
        a.push(("offset", real(def.offset)));
    }
    a
}

fn unit_defs(what: &str, mut names: Vec<&str>) -> Result<Vec<&'static units::UnitDef>, Error> {
    names.retain(|u| !u.is_empty());
    names.sort_unstable();
    names.dedup();
    names
        .iter()
        .map(|u| {
            units::lookup(u)
                .ok_or_else(|| Error::Table(format!("SSP {what}: unit {u:?} is not defined")))
        })
        .collect()
}

/// `<ssd:Units>` / `<ssv:Units>`: each unit with its SI `BaseUnit` (nothing if none is used).
fn write_units<W: std::io::Write>(
    w: &mut Writer<W>,
    tag: &str,
    defs: &[&units::UnitDef],
) -> std::io::Result<()> {
    if defs.is_empty() {
        return Ok(());
    }
    w.create_element(tag).write_inner_content(|w| {
        for def in defs {
            w.create_element("ssc:Unit")
                .with_attribute(("name", def.name))
                .write_inner_content(|w| {
                    let attrs = base_unit_attrs(def);
                    w.create_element("ssc:BaseUnit")
                        .with_attributes(attrs.iter().map(|(k, v)| (*k, v.as_str())))
                        .write_empty()?;
                    Ok(())
                })?;
        }
        Ok(())
    })?;
    Ok(())
}

/// `SystemStructure.ssd` of `sys`.
pub fn ssd_xml(sys: &System) -> Result<String, Error> {
    sys.check()?;
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
        .map_err(xml_err)?;
    let unit_defs = unit_defs(sys.name, sys.units())?;
    w.create_element("ssd:SystemStructureDescription")
        .with_attributes([
            ("xmlns:ssc", NS_SSC),
            ("xmlns:ssd", NS_SSD),
            ("xmlns:ssv", NS_SSV),
            ("version", "1.0"),
            ("name", sys.name),
            ("generationTool", &generation_tool()),
        ])
        .write_inner_content(|w| {
            w.create_element("ssd:System")
                .with_attributes([
                    ("name", sys.name),
                    ("description", sys.description.as_str()),
                ])
                .write_inner_content(|w| {
                    let default = format!("resources/{}.ssv", sys.parameter_sets[0].name);
                    w.create_element("ssd:ParameterBindings")
                        .write_inner_content(|w| {
                            w.create_element("ssd:ParameterBinding")
                                .with_attribute(("source", default.as_str()))
                                .write_empty()?;
                            Ok(())
                        })?;
                    w.create_element("ssd:Elements").write_inner_content(|w| {
                        for c in &sys.components {
                            let source = c.source();
                            w.create_element("ssd:Component")
                                .with_attributes([
                                    ("name", c.name),
                                    ("type", "application/x-fmu-sharedlibrary"),
                                    ("source", source.as_str()),
                                ])
                                .write_inner_content(|w| {
                                    w.create_element("ssd:Connectors").write_inner_content(
                                        |w| {
                                            for k in &c.connectors {
                                                w.create_element("ssd:Connector")
                                                    .with_attributes([
                                                        ("name", k.name.as_str()),
                                                        ("kind", k.kind.as_str()),
                                                    ])
                                                    .write_inner_content(|w| {
                                                        let real = w.create_element("ssc:Real");
                                                        if k.unit.is_empty() {
                                                            real.write_empty()?;
                                                        } else {
                                                            real.with_attribute((
                                                                "unit",
                                                                k.unit.as_str(),
                                                            ))
                                                            .write_empty()?;
                                                        }
                                                        Ok(())
                                                    })?;
                                            }
                                            Ok(())
                                        },
                                    )?;
                                    Ok(())
                                })?;
                        }
                        Ok(())
                    })?;
                    w.create_element("ssd:Connections")
                        .write_inner_content(|w| {
                            for c in &sys.connections {
                                w.create_element("ssd:Connection")
                                    .with_attributes([
                                        ("startElement", c.from.0),
                                        ("startConnector", c.from.1),
                                        ("endElement", c.to.0),
                                        ("endConnector", c.to.1),
                                    ])
                                    .write_empty()?;
                            }
                            Ok(())
                        })?;
                    Ok(())
                })?;
            write_units(w, "ssd:Units", &unit_defs)?;
            w.create_element("ssd:DefaultExperiment")
                .with_attributes([
                    ("startTime", "0.0"),
                    ("stopTime", real(sys.stop_time_s).as_str()),
                ])
                .write_empty()?;
            Ok(())
        })
        .map_err(xml_err)?;
    String::from_utf8(w.into_inner()).map_err(|e| Error::Package(format!("SSP XML: {e}")))
}

/// The `.ssv` file of parameter set `set` (units from the components' tables).
pub fn ssv_xml(sys: &System, set: &ParameterSet) -> Result<String, Error> {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
        .map_err(xml_err)?;
    let comment = format!(" {} ", set.description.replace("--", "–"));
    w.write_event(Event::Comment(quick_xml::events::BytesText::from_escaped(
        comment.as_str(),
    )))
    .map_err(xml_err)?;
    let mut rows = Vec::new();
    for p in &set.parameters {
        let unit = sys
            .component(p.component)?
            .variables
            .iter()
            .find(|v| v.name == p.variable)
            .map_or("", |v| v.unit.as_str());
        rows.push((
            format!("{}.{}", p.component, p.variable),
            real(p.value),
            unit,
        ));
    }
    let defs = unit_defs(&set.name, rows.iter().map(|r| r.2).collect())?;
    w.create_element("ssv:ParameterSet")
        .with_attributes([
            ("xmlns:ssc", NS_SSC),
            ("xmlns:ssv", NS_SSV),
            ("version", "1.0"),
            ("name", set.name.as_str()),
        ])
        .write_inner_content(|w| {
            w.create_element("ssv:Parameters")
                .write_inner_content(|w| {
                    for (name, value, unit) in &rows {
                        w.create_element("ssv:Parameter")
                            .with_attribute(("name", name.as_str()))
                            .write_inner_content(|w| {
                                let e = w
                                    .create_element("ssv:Real")
                                    .with_attribute(("value", value.as_str()));
                                if unit.is_empty() {
                                    e.write_empty()?;
                                } else {
                                    e.with_attribute(("unit", *unit)).write_empty()?;
                                }
                                Ok(())
                            })?;
                    }
                    Ok(())
                })?;
            write_units(w, "ssv:Units", &defs)
        })
        .map_err(xml_err)?;
    String::from_utf8(w.into_inner()).map_err(|e| Error::Package(format!("SSP XML: {e}")))
}

fn generation_tool() -> String {
    format!("feeder fmu {}", env!("CARGO_PKG_VERSION"))
}

/// Writes `<out_dir>/<system name>.ssp` (temporary file, then renamed: an interrupted build
/// leaves no half package). Returns its path.
pub fn write_ssp(sys: &System, out_dir: &Path) -> Result<PathBuf, Error> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |e: std::io::Error| Error::Io { path, source: e }
    };
    let ssd = ssd_xml(sys)?;
    let ssvs = sys
        .parameter_sets
        .iter()
        .map(|s| Ok((format!("resources/{}.ssv", s.name), ssv_xml(sys, s)?)))
        .collect::<Result<Vec<_>, Error>>()?;
    let fmus = sys
        .components
        .iter()
        .map(|c| {
            std::fs::read(&c.archive)
                .map(|b| (c.source(), b))
                .map_err(io(&c.archive))
        })
        .collect::<Result<Vec<_>, Error>>()?;
    std::fs::create_dir_all(out_dir).map_err(io(out_dir))?;
    let out = out_dir.join(format!("{}.ssp", sys.name));
    let part = part_path(&out);
    let file = std::fs::File::create(&part).map_err(io(&part))?;
    let mut zip = zip::ZipWriter::new(file);
    let zerr = |e: zip::result::ZipError| Error::Package(format!("{}.ssp: {e}", sys.name));
    let deflate = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    // the FMUs are zip files already
    let stored =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    let mut add = |name: &str, data: &[u8], opts| -> Result<(), Error> {
        zip.start_file(name, opts).map_err(zerr)?;
        zip.write_all(data).map_err(io(&part))?;
        Ok(())
    };
    add("SystemStructure.ssd", ssd.as_bytes(), deflate)?;
    for (name, text) in &ssvs {
        add(name, text.as_bytes(), deflate)?;
    }
    for (name, bytes) in &fmus {
        add(name, bytes, stored)?;
    }
    zip.finish().map_err(zerr)?;
    std::fs::rename(&part, &out).map_err(io(&out))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn var(name: &'static str, causality: Causality, unit: &'static str) -> VarInfo {
        VarInfo {
            name: name.into(),
            causality,
            real: true,
            unit: unit.into(),
            has_start: causality != Causality::Output,
            min: Some(0.0),
            max: Some(1e6),
        }
    }

    /// A drive (speed out, force in, one parameter) and a load (speed in, force out).
    fn system() -> System {
        let drive = Component::from_table(
            "drive",
            PathBuf::from("Drive.fmu"),
            vec![
                var("force_n", Causality::Input, "N"),
                var("speed_mps", Causality::Output, "m/s"),
                var("resistance_n", Causality::Input, "N"),
                var("mass_kg", Causality::Parameter, "kg"),
            ],
            &["force_n", "speed_mps"],
        )
        .unwrap();
        let load = Component::from_table(
            "load",
            PathBuf::from("Load.fmu"),
            vec![
                var("speed_mps", Causality::Input, "m/s"),
                var("force_n", Causality::Output, "N"),
            ],
            &["speed_mps", "force_n"],
        )
        .unwrap();
        System {
            name: "Test",
            description: "test".into(),
            components: vec![drive, load],
            connections: vec![
                Connection {
                    from: ("drive", "speed_mps"),
                    to: ("load", "speed_mps"),
                },
                Connection {
                    from: ("load", "force_n"),
                    to: ("drive", "force_n"),
                },
            ],
            parameter_sets: vec![ParameterSet {
                name: "base".into(),
                description: "base -- case".into(),
                parameters: vec![
                    Parameter {
                        component: "drive",
                        variable: "mass_kg",
                        value: 10.0,
                    },
                    Parameter {
                        component: "drive",
                        variable: "resistance_n",
                        value: 5e3,
                    },
                ],
            }],
            stop_time_s: 15.0,
        }
    }

    fn err(sys: &System) -> String {
        sys.check().unwrap_err().to_string()
    }

    #[test]
    fn a_consistent_system_passes_and_writes_its_units() {
        let sys = system();
        sys.check().unwrap();
        let ssd = ssd_xml(&sys).unwrap();
        let doc = roxmltree::Document::parse(&ssd).unwrap();
        let units: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("Unit"))
            .filter_map(|n| n.attribute("name"))
            .collect();
        assert_eq!(units, ["N", "m/s"]);
        let n = doc
            .descendants()
            .find(|n| n.has_tag_name("Unit") && n.attribute("name") == Some("N"))
            .unwrap();
        let bu = n.first_element_child().unwrap();
        assert_eq!(
            (bu.attribute("kg"), bu.attribute("m"), bu.attribute("s")),
            (Some("1"), Some("1"), Some("-2"))
        );
        let ssv = ssv_xml(&sys, &sys.parameter_sets[0]).unwrap();
        let doc = roxmltree::Document::parse(&ssv).unwrap();
        let names: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("Parameter"))
            .filter_map(|n| n.attribute("name"))
            .collect();
        assert_eq!(names, ["drive.mass_kg", "drive.resistance_n"]);
    }

    #[test]
    fn connections_must_join_an_output_to_an_input_of_the_same_unit() {
        let mut sys = system();
        sys.connections[0].from = ("drive", "force_n");
        assert!(err(&sys).contains("no output connector"), "{}", err(&sys));
        let mut sys = system();
        sys.components[1].connectors[0].unit = "rpm".into();
        assert!(err(&sys).contains("units differ"), "{}", err(&sys));
        let mut sys = system();
        sys.connections.pop();
        assert!(
            err(&sys).contains("drive.force_n has 0 connections"),
            "{}",
            err(&sys)
        );
        assert!(
            Component::from_table("x", PathBuf::new(), vec![], &["nothing"])
                .unwrap_err()
                .to_string()
                .contains("no variable")
        );
    }

    #[test]
    fn parameter_values_must_name_a_settable_variable_in_range() {
        let set = |component, variable, value| {
            let mut sys = system();
            sys.parameter_sets[0].parameters = vec![Parameter {
                component,
                variable,
                value,
            }];
            sys
        };
        assert!(err(&set("drive", "speed_mps", 1.0)).contains("not a real settable"));
        assert!(err(&set("drive", "force_n", 1.0)).contains("connected input"));
        assert!(err(&set("drive", "nothing", 1.0)).contains("no variable"));
        assert!(err(&set("motor", "mass_kg", 1.0)).contains("no component"));
        let e = err(&set("drive", "mass_kg", -1.0));
        assert!(e.contains("drive.mass_kg") && e.contains("outside"), "{e}");
        assert!(err(&set("drive", "mass_kg", f64::NAN)).contains("outside"));
        set("drive", "mass_kg", 1e6).check().unwrap();
    }

    #[test]
    fn a_missing_archive_leaves_nothing_behind() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let e = write_ssp(&system(), &out).unwrap_err().to_string();
        assert!(e.contains("Drive.fmu"), "{e}");
        assert!(!out.exists());
        // with the archives present the package holds the SSD, the set and both FMUs
        let mut sys = system();
        for c in &mut sys.components {
            let p = dir.path().join(c.archive.file_name().unwrap());
            std::fs::write(&p, b"not checked here").unwrap();
            c.archive = p;
        }
        let p = write_ssp(&sys, &out).unwrap();
        let z = zip::ZipArchive::new(std::fs::File::open(&p).unwrap()).unwrap();
        let mut names: Vec<&str> = z.file_names().collect();
        names.sort_unstable();
        assert_eq!(
            names,
            [
                "SystemStructure.ssd",
                "resources/Drive.fmu",
                "resources/Load.fmu",
                "resources/base.ssv"
            ]
        );
        let left: Vec<_> = std::fs::read_dir(&out).unwrap().collect();
        assert_eq!(left.len(), 1, "only the package: {left:?}");
    }

    #[test]
    fn an_archives_table_read_back_is_the_models_table() {
        use crate::models::DriveModel;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("FeederDrive.fmu");
        let mut z = zip::ZipWriter::new(std::fs::File::create(&p).unwrap());
        z.start_file(
            "modelDescription.xml",
            zip::write::SimpleFileOptions::default(),
        )
        .unwrap();
        z.write_all(crate::xml::model_description_fmi2::<DriveModel>().as_bytes())
            .unwrap();
        z.finish().unwrap();
        let from_xml = archive_variables(&p).unwrap();
        let from_table = Component::of::<DriveModel>("d", p.clone(), &[])
            .unwrap()
            .variables;
        assert_eq!(from_xml.len(), from_table.len());
        for (a, b) in from_xml.iter().zip(&from_table) {
            assert_eq!(a, b);
        }
        let missing = dir.path().join("none.fmu");
        assert!(
            archive_variables(&missing)
                .unwrap_err()
                .to_string()
                .contains("none.fmu")
        );
    }
}
