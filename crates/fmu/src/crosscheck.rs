//! FMI cross-check result sets of the exported FMUs (the layout of the Modelica Association's
//! fmi-cross-check repository): per archive a folder
//! `fmus/<2.0|3.0>/cs/<platform>/feeder/<version>/<Model>/` with `<Model>.fmu`,
//! `<Model>_in.csv` (the inputs, piecewise linear), `<Model>_ref.csv` (the outputs computed
//! by the exporting tool — the model through its Rust state machine [`Instance`], without
//! the C interface), `<Model>_ref.opt` (start, stop, step, relative tolerance) and
//! `ReadMe.md`. An importer (fmpy in the project's tests) runs the archive on `_in.csv` and
//! compares with `_ref.csv`, writing its `passed` beside its result.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::Error;
use crate::instance::{Instance, Status};
use crate::model::CoSimModel;
use crate::models::{DriveModel, LoadSurrogate, drive, load_surrogate};
use crate::package::FmuTarget;
use crate::variable::{Access, Causality};

/// Exporting tool name in the cross-check tree.
pub const TOOL: &str = "feeder";

/// One input as a piecewise-linear signal: (time [s], value) points, held beyond the last.
#[derive(Debug, Clone)]
pub struct Signal {
    /// Variable name.
    pub name: &'static str,
    /// Value reference.
    pub vr: u32,
    /// Points, strictly increasing in time.
    pub points: Vec<(f64, f64)>,
}

impl Signal {
    /// The value at `t` (linear between points, held outside).
    pub fn at(&self, t: f64) -> f64 {
        let p = &self.points;
        match p.iter().position(|&(ti, _)| ti > t) {
            None => p[p.len() - 1].1,
            Some(0) => p[0].1,
            Some(k) => {
                let ((t0, y0), (t1, y1)) = (p[k - 1], p[k]);
                y0 + (y1 - y0) * (t - t0) / (t1 - t0)
            }
        }
    }
}

/// The experiment of one cross-check case.
#[derive(Debug, Clone)]
pub struct Case {
    /// Stop time [s] (start 0).
    pub stop_s: f64,
    /// Communication step [s].
    pub step_s: f64,
    /// Interval of the `_ref.csv` rows [s] (a multiple of the step).
    pub output_interval_s: f64,
    /// Inputs; the others keep their start values.
    pub inputs: Vec<Signal>,
    /// What the case shows, for `ReadMe.md`.
    pub description: &'static str,
    /// Outputs left out of `_ref.csv`: numerical diagnostics at round-off level, which no
    /// tolerance band relative to their own range can compare.
    pub excluded: &'static [&'static str],
}

/// The case of model `M`: a full-hopper direct-on-line start of the drive; the load curve
/// through a belt run-up.
pub trait CrossCheck: CoSimModel {
    /// The experiment.
    fn case() -> Case;
}

impl CrossCheck for DriveModel {
    fn case() -> Case {
        let constant = |name, vr, v| Signal {
            name,
            vr,
            points: vec![(0.0, v), (8.0, v)],
        };
        Case {
            stop_s: 8.0,
            step_s: 1e-3,
            output_interval_s: 1e-2,
            inputs: vec![
                // the site's back-calculated hopper shear and conveyor resistance of CV014
                constant("belt_shear_force_n", drive::vr::SHEAR_FORCE, 90.89e3),
                constant("load_resistance_n", drive::vr::RESISTANCE, 45.82e3),
                constant("supply_voltage_scale", drive::vr::VOLTAGE_SCALE, 1.0),
            ],
            description: "Direct-on-line start of the drive against the site's hopper shear \
                          (90.89 kN) and conveyor resistance (45.82 kN) of CV014, contactor \
                          closed at t = 0, rated supply.",
            // the energy-balance residual of the integrator: round-off, ≈ 1e-3 J of 0.9 MJ
            excluded: &["energy.balance_error_j"],
        }
    }
}

impl CrossCheck for LoadSurrogate {
    fn case() -> Case {
        Case {
            stop_s: 4.0,
            step_s: 1e-3,
            output_interval_s: 1e-2,
            inputs: vec![Signal {
                name: crate::models::belt_load::BELT_SPEED,
                vr: load_surrogate::vr::BELT_SPEED,
                points: vec![(0.0, 0.0), (1.0, 0.0), (2.0, 0.7), (4.0, 0.7)],
            }],
            description: "The belt at rest for 1 s, run up to 0.7 m/s over 1 s, then running: \
                          the shear force from standstill (breakaway) to the running level, \
                          and the acceleration estimate.",
            excluded: &[],
        }
    }
}

/// The model's outputs (name, value reference), in table order.
fn outputs<M: CrossCheck>() -> Vec<(&'static str, u32)> {
    let excluded = M::case().excluded;
    M::variables()
        .iter()
        .filter(|v| v.causality == Causality::Output && matches!(v.access, Access::Real { .. }))
        .filter(|v| !excluded.contains(&v.name))
        .map(|v| (v.name, v.vr))
        .collect()
}

/// Runs the case through the model's state machine: the inputs are set at each communication
/// point before the step (as a master does), the outputs read after it. Returns the rows of
/// `_ref.csv` (time first).
pub fn reference<M: CrossCheck>(resources: Option<&Path>) -> Result<Vec<Vec<f64>>, Error> {
    let case = M::case();
    let outs = outputs::<M>();
    let vrs: Vec<u32> = outs.iter().map(|o| o.1).collect();
    let mut inst = Instance::<M>::new("crosscheck", resources, false, Box::new(|_, _, _| {}))?;
    let fail =
        |what: &str, s: Status| Error::Model(format!("cross-check run: {what} returned {s:?}"));
    let ok = |s: Status| matches!(s, Status::Ok | Status::Warning);
    let set_inputs = |inst: &mut Instance<M>, t: f64| -> Result<(), Error> {
        for sig in &case.inputs {
            let s = inst.set_real(&[sig.vr], &[sig.at(t)]);
            if !ok(s) {
                return Err(fail(sig.name, s));
            }
        }
        Ok(())
    };
    let s = inst.setup_experiment(0.0, Some(case.stop_s));
    if !ok(s) {
        return Err(fail("setup_experiment", s));
    }
    let s = inst.enter_initialization_mode();
    if !ok(s) {
        return Err(fail("enter_initialization_mode", s));
    }
    set_inputs(&mut inst, 0.0)?;
    let s = inst.exit_initialization_mode();
    if !ok(s) {
        return Err(fail("exit_initialization_mode", s));
    }
    let mut rows = Vec::new();
    let mut y = vec![0.0; vrs.len()];
    let n = (case.stop_s / case.step_s).round() as usize;
    let every = (case.output_interval_s / case.step_s).round().max(1.0) as usize;
    for k in 0..=n {
        let t = k as f64 * case.step_s;
        if k % every == 0 {
            let s = inst.get_real(&vrs, &mut y);
            if !ok(s) {
                return Err(fail("get_real", s));
            }
            let mut row = vec![t];
            row.extend_from_slice(&y);
            rows.push(row);
        }
        if k == n {
            break;
        }
        set_inputs(&mut inst, t)?;
        let s = inst.do_step(t, case.step_s);
        if !ok(s) {
            return Err(fail("do_step", s));
        }
    }
    Ok(rows)
}

fn csv(header: &[&str], rows: &[Vec<f64>]) -> String {
    let mut o = String::new();
    let quoted: Vec<String> = header.iter().map(|h| format!("\"{h}\"")).collect();
    o.push_str(&quoted.join(","));
    o.push('\n');
    for r in rows {
        let cells: Vec<String> = r.iter().map(|x| format!("{x:?}")).collect();
        o.push_str(&cells.join(","));
        o.push('\n');
    }
    o
}

/// Writes `text` to `path` through a temporary file and a rename.
fn write_atomic(path: &Path, text: &[u8]) -> Result<(), Error> {
    let io = |e| Error::Io {
        path: path.to_path_buf(),
        source: e,
    };
    let tmp = crate::package::part_path(path);
    std::fs::write(&tmp, text).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// Writes the cross-check folder of archive `t` (already built at `archive`) below `root`.
/// Returns the folder.
pub fn write_case<M: CrossCheck>(
    t: &FmuTarget,
    archive: &Path,
    resources: Option<&Path>,
    root: &Path,
) -> Result<PathBuf, Error> {
    let case = M::case();
    let model = M::INFO.model_identifier;
    let dir = root
        .join("fmus")
        .join(t.version.label())
        .join("cs")
        .join(t.version.platform_dir())
        .join(TOOL)
        .join(env!("CARGO_PKG_VERSION"))
        .join(model);
    // the archive first: a missing one leaves no folder behind
    let bytes = std::fs::read(archive).map_err(|e| Error::Io {
        path: archive.to_path_buf(),
        source: e,
    })?;
    std::fs::create_dir_all(&dir).map_err(|e| Error::Io {
        path: dir.clone(),
        source: e,
    })?;
    write_atomic(&dir.join(format!("{model}.fmu")), &bytes)?;
    // inputs at every point of every signal
    let mut times: Vec<f64> = case
        .inputs
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let mut header = vec!["time"];
    header.extend(case.inputs.iter().map(|s| s.name));
    let rows: Vec<Vec<f64>> = times
        .iter()
        .map(|&t| {
            let mut r = vec![t];
            r.extend(case.inputs.iter().map(|s| s.at(t)));
            r
        })
        .collect();
    write_atomic(
        &dir.join(format!("{model}_in.csv")),
        csv(&header, &rows).as_bytes(),
    )?;
    let outs = outputs::<M>();
    let mut header = vec!["time"];
    header.extend(outs.iter().map(|o| o.0));
    let rows = reference::<M>(resources)?;
    write_atomic(
        &dir.join(format!("{model}_ref.csv")),
        csv(&header, &rows).as_bytes(),
    )?;
    let opt = format!(
        "StartTime,0.0\nStopTime,{:?}\nStepSize,{:?}\nRelTol,0.0001\nOutputInterval,{:?}\n",
        case.stop_s, case.step_s, case.output_interval_s
    );
    write_atomic(&dir.join(format!("{model}_ref.opt")), opt.as_bytes())?;
    let mut readme = String::new();
    let _ = writeln!(
        readme,
        "# {model} (FMI {}, co-simulation, {})\n\n{}\n\n{}\n\n\
         `{model}_ref.csv` is the model run by the exporting tool ({TOOL} {}) through its own \
         state machine, without the C interface, with the inputs of `{model}_in.csv` set at \
         every communication point (step {} s) before the step; outputs every {} s. The \
         archive's `documentation/index.html` describes the model and its variables.",
        t.version.label(),
        t.version.platform_dir(),
        M::INFO.description,
        case.description,
        env!("CARGO_PKG_VERSION"),
        case.step_s,
        case.output_interval_s
    );
    write_atomic(&dir.join("ReadMe.md"), readme.as_bytes())?;
    Ok(dir)
}

/// Writes the cross-check folder of archive `t` with the reference run on the archive's own
/// `resources/` (unpacked next to `root` and removed afterwards): for a model whose resources
/// are made at build time, such as the DEM's settled fill, so that the reference is what
/// ships. Returns the folder.
pub fn write_case_from_archive<M: CrossCheck>(
    t: &FmuTarget,
    archive: &Path,
    root: &Path,
) -> Result<PathBuf, Error> {
    let staging = root.join(format!(".resources-{}", M::INFO.model_identifier));
    let _ = std::fs::remove_dir_all(&staging);
    let result = unpack_resources(archive, &staging)
        .and_then(|res| write_case::<M>(t, archive, Some(&res), root));
    let _ = std::fs::remove_dir_all(&staging);
    result
}

/// Unpacks the `resources/` entries of `archive` into `dir`; returns `dir/resources`.
fn unpack_resources(archive: &Path, dir: &Path) -> Result<PathBuf, Error> {
    let bad = |m: String| Error::Package(format!("{}: {m}", archive.display()));
    let mut zip = crate::package::open_archive(archive)?;
    let res = dir.join("resources");
    std::fs::create_dir_all(&res).map_err(|e| Error::Io {
        path: res.clone(),
        source: e,
    })?;
    for i in 0..zip.len() {
        let mut entry = zip.by_index(i).map_err(|e| bad(e.to_string()))?;
        // `enclosed_name` refuses absolute paths and `..`
        let Some(name) = entry.enclosed_name() else {
            return Err(bad(format!("unsafe entry name {:?}", entry.name())));
        };
        if !name.starts_with("resources") || entry.is_dir() {
            continue;
        }
        let path = dir.join(name);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| Error::Io {
                path: parent.to_path_buf(),
                source: e,
            })?;
        }
        let mut out = std::fs::File::create(&path).map_err(|e| Error::Io {
            path: path.clone(),
            source: e,
        })?;
        std::io::copy(&mut entry, &mut out).map_err(|e| Error::Io { path, source: e })?;
    }
    Ok(res)
}

/// Writes the cross-check folders of every archive of [`crate::package::targets`] found in
/// `fmu_dir`, below `root`, with the resources of `models_dir`.
pub fn write_all(fmu_dir: &Path, models_dir: &Path, root: &Path) -> Result<Vec<PathBuf>, Error> {
    crate::package::targets()
        .iter()
        .map(|t| {
            let archive = fmu_dir.join(t.file_name);
            match t.info.model_identifier {
                id if id == DriveModel::INFO.model_identifier => {
                    write_case::<DriveModel>(t, &archive, Some(models_dir), root)
                }
                id if id == LoadSurrogate::INFO.model_identifier => {
                    write_case::<LoadSurrogate>(t, &archive, Some(models_dir), root)
                }
                id => Err(Error::Package(format!("no cross-check case for {id}"))),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signals_are_piecewise_linear_and_held() {
        let s = Signal {
            name: "x",
            vr: 1,
            points: vec![(0.0, 0.0), (1.0, 0.0), (2.0, 0.7)],
        };
        assert_eq!(s.at(-1.0), 0.0);
        assert!((s.at(1.5) - 0.35).abs() < 1e-12);
        assert_eq!(s.at(5.0), 0.7);
    }

    #[test]
    fn only_the_archives_resources_are_unpacked() {
        use std::io::Write as _;
        let dir = tempfile::tempdir().unwrap();
        let archive = dir.path().join("m.fmu");
        let mut z = zip::ZipWriter::new(std::fs::File::create(&archive).unwrap());
        let opt = zip::write::SimpleFileOptions::default();
        for (name, text) in [
            ("modelDescription.xml", "<x/>"),
            ("resources/a.toml", "a = 1"),
            ("resources/sub/b.bin", "b"),
            ("binaries/linux64/m.so", "elf"),
        ] {
            z.start_file(name, opt).unwrap();
            z.write_all(text.as_bytes()).unwrap();
        }
        z.finish().unwrap();
        let out = dir.path().join("unpacked");
        let res = unpack_resources(&archive, &out).unwrap();
        assert_eq!(
            std::fs::read_to_string(res.join("a.toml")).unwrap(),
            "a = 1"
        );
        assert_eq!(std::fs::read_to_string(res.join("sub/b.bin")).unwrap(), "b");
        assert!(!out.join("modelDescription.xml").exists());
        assert!(!out.join("binaries").exists());
    }

    #[test]
    fn the_surrogate_reference_runs_up_with_its_input() {
        let rows = reference::<LoadSurrogate>(None).unwrap();
        let case = LoadSurrogate::case();
        assert_eq!(
            rows.len(),
            (case.stop_s / case.output_interval_s).round() as usize + 1
        );
        // time strictly increasing on the output grid
        assert!(rows.windows(2).all(|w| w[1][0] > w[0][0]));
        let outs = outputs::<LoadSurrogate>();
        let k = 1 + outs.iter().position(|o| o.0 == "shear_force_n").unwrap();
        // a force at standstill (breakaway) and running, finite everywhere
        assert!(rows.iter().all(|r| r[k].is_finite() && r[k] > 0.0));
    }
}
