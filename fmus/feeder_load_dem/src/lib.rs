//! The `FeederLoadDEM` FMU (FMI 2.0 and 3.0 Co-Simulation, one library): the feeder DEM of the application crate
//! (`feeder_dem`, the same model `feeder dem` and `feeder startup --fidelity dem`
//! run) as a belt load. Input: belt speed; outputs: horizontal shear force of the material
//! on the belt, mass flows, bed height, particle count.
//!
//! `resources/` (written at build time by [`package`], `feeder fmu build`):
//! - `scenario.toml` — the scenario the fill was made from (`models/cv014.toml` by default),
//! - the calibration file it names (`dem_calibration.toml`: the friction coefficients),
//! - `fill.ckpt` — the filled and settled hopper (`FeederDem::save`), so instantiation does
//!   not repeat the minutes-long fill,
//! - `fill.toml` — [`FillInfo`]: the fill's cache key, checked against the settings
//!   recomputed from the two TOML files at instantiation.
//!
//! Time: the DEM clock starts at the end of the fill (switch-on). `fmi2DoStep(t, h)` runs
//! whole DEM steps up to DEM time `t_switch_on + (t + h − startTime)` (as
//! `feeder_cosim::DemLoad` does for the Rust master); a communication step shorter than half
//! a DEM step runs no DEM step and keeps the outputs — the time still accumulates, so a
//! sequence of short steps advances the DEM when their sum reaches the next step.

#![warn(missing_docs)]

pub mod package;

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use feeder_dem::{self, DemSettings, FeederDem, FeederDemError, RobertsPressure};
use feeder_model::scenario::Scenario;
use fmu::Error;
use fmu::crosscheck::{self, Case, CrossCheck, Signal};
use fmu::model::{CoSimModel, ModelInfo};
use fmu::package::{FmiVersion, FmuTarget};
use fmu::variable::{Variable, int_output, int_param, real_input, real_output, real_param};
use serde::{Deserialize, Serialize};

/// Scenario file name in `resources/`.
pub const SCENARIO_FILE: &str = "scenario.toml";
/// Fill checkpoint in `resources/`.
pub const CHECKPOINT_FILE: &str = "fill.ckpt";
/// Fill description in `resources/`.
pub const FILL_INFO_FILE: &str = "fill.toml";

/// Value references of `FeederLoadDEM`.
pub mod vr {
    /// Input: belt speed [m/s] (the belt-load interface, `fmu::models::belt_load`).
    pub const BELT_SPEED: u32 = fmu::models::belt_load::BELT_SPEED_VR;
    /// Parameter: DEM worker threads (0 = the scenario's `dem.threads`).
    pub const DEM_THREADS: u32 = 2;
    /// Parameter: window of the discharge mass flow [s].
    pub const DISCHARGE_WINDOW: u32 = 3;
    /// Output: shear force, clamped at 0 [N].
    pub const SHEAR_FORCE: u32 = fmu::models::belt_load::SHEAR_FORCE_VR;
    /// Output: shear force as the DEM averages it (may dip below 0 at rest) [N].
    pub const SHEAR_FORCE_MEAN: u32 = 11;
    /// Output: mass flow through the plane past the gate [t/h].
    pub const GATE_FLOW: u32 = 12;
    /// Output: discharge mass flow over the trailing window [t/h].
    pub const DISCHARGE_FLOW: u32 = 13;
    /// Output: mass discharged since switch-on [kg].
    pub const DISCHARGED_MASS: u32 = 14;
    /// Output: bed height past the gate [m].
    pub const BED_HEIGHT: u32 = 15;
    /// Output: vertical load of the material on the belt [N].
    pub const BELT_LOAD: u32 = 16;
    /// Output: DEM time since switch-on [s].
    pub const DEM_TIME: u32 = 17;
    /// Output: particles in the DEM.
    pub const PARTICLES: u32 = 18;
}

/// What `resources/fill.toml` says about the checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FillInfo {
    /// Cache key of the fill (`feeder_dem::run::fill_key`), hexadecimal.
    pub fill_key: String,
    /// Scenario the fill was made from (name and file at build time).
    pub scenario: String,
    /// Where the friction coefficients came from.
    pub friction_source: String,
    /// Friction coefficients μs coal–coal, coal–steel, coal–rubber, μr.
    pub friction: [f64; 4],
    /// Particles at switch-on.
    pub particles: usize,
    /// DEM time at switch-on (end of the fill) [s].
    pub t_switch_on_s: f64,
    /// DEM time step [s].
    pub time_step_s: f64,
}

/// The `modelDescription.xml` of `FeederLoadDEM.fmu` (FMI 2.0 CS), generated from the
/// variable table: what `feeder fmu describe FeederLoadDEM.fmu` prints (through
/// `feeder-load-dem-package --describe`). Needs no resources and no DEM fill.
pub fn model_description() -> String {
    fmu::xml::model_description_fmi2::<FeederLoadDem>()
}

/// The FMI 3.0 `modelDescription.xml` of `FeederLoadDEM_fmi3.fmu`.
pub fn model_description_fmi3() -> String {
    fmu::xml::model_description_fmi3::<FeederLoadDem>()
}

/// The scenario, its resolved DEM settings and the fill, read once per instantiation and
/// shared (read-only) by the copies of the model.
#[derive(Debug)]
pub struct Resources {
    /// `resources/` folder.
    pub dir: PathBuf,
    /// DEM settings from `scenario.toml` and the calibration file.
    pub settings: DemSettings,
    /// Overburden pressure law of the lid.
    pub law: Option<RobertsPressure>,
    /// `fill.ckpt`.
    pub checkpoint: Vec<u8>,
    /// `fill.toml`.
    pub info: FillInfo,
}

fn dem_err(what: &str) -> impl Fn(FeederDemError) -> Error + '_ {
    move |e| Error::Model(format!("{what}: {e}"))
}

impl Resources {
    /// Reads and checks `dir` (the FMU's unpacked `resources/`).
    pub fn load(dir: &Path) -> Result<Self, Error> {
        let scen = dir.join(SCENARIO_FILE);
        let sc = Scenario::load(&scen).map_err(|e| Error::Parse {
            file: scen.display().to_string(),
            msg: e.to_string(),
        })?;
        let settings = DemSettings::from_scenario(&sc).map_err(dem_err("DEM settings"))?;
        let law = feeder_dem::overburden_law(&sc, &settings)
            .map_err(dem_err("overburden law"))?
            .map(|l| l.0);
        let info_path = dir.join(FILL_INFO_FILE);
        let text = std::fs::read_to_string(&info_path).map_err(|e| Error::Io {
            path: info_path.clone(),
            source: e,
        })?;
        let info: FillInfo = toml::from_str(&text).map_err(|e| Error::Parse {
            file: info_path.display().to_string(),
            msg: e.to_string(),
        })?;
        let key = feeder_dem::run::fill_key_hex(&settings, law.as_ref());
        if key != info.fill_key {
            return Err(Error::Model(format!(
                "{}: the fill was computed for settings with key {}, but {} and its \
                 calibration file give key {key}; rebuild the FMU (`feeder fmu build`)",
                info_path.display(),
                info.fill_key,
                scen.display()
            )));
        }
        let ckpt = dir.join(CHECKPOINT_FILE);
        let checkpoint = std::fs::read(&ckpt).map_err(|e| Error::Io {
            path: ckpt,
            source: e,
        })?;
        Ok(Resources {
            dir: dir.to_path_buf(),
            settings,
            law,
            checkpoint,
            info,
        })
    }
}

/// Output values at the last communication point.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Outputs {
    /// Shear force clamped at 0 [N].
    pub shear_force_n: f64,
    /// Shear force, DEM mean over the last step [N].
    pub shear_force_mean_n: f64,
    /// Gate mass flow [t/h].
    pub gate_flow_tph: f64,
    /// Discharge mass flow over the window [t/h].
    pub discharge_flow_tph: f64,
    /// Mass discharged since switch-on [kg].
    pub discharged_kg: f64,
    /// Bed height past the gate [m].
    pub bed_height_m: f64,
    /// Vertical load on the belt [N].
    pub belt_load_n: f64,
    /// DEM time since switch-on [s].
    pub dem_time_s: f64,
    /// Particles.
    pub particles: i32,
}

/// The running DEM (after initialization).
#[derive(Debug)]
struct Run {
    dem: FeederDem,
    t_switch_on_s: f64,
    start_time_s: f64,
    discharged_at_switch_on_kg: f64,
    /// (DEM time since switch-on, discharged mass) history for the windowed discharge flow.
    hist: VecDeque<(f64, f64)>,
}

impl Run {
    fn duplicate(&self) -> Result<Self, Error> {
        let bytes = self.dem.save().map_err(dem_err("saving the FMU state"))?;
        let dem = FeederDem::load(&bytes, &self.dem.settings, self.dem.overburden)
            .map_err(dem_err("restoring the FMU state"))?;
        Ok(Run {
            dem,
            t_switch_on_s: self.t_switch_on_s,
            start_time_s: self.start_time_s,
            discharged_at_switch_on_kg: self.discharged_at_switch_on_kg,
            hist: self.hist.clone(),
        })
    }
}

/// The DEM belt-load model.
#[derive(Debug)]
pub struct FeederLoadDem {
    res: Arc<Resources>,
    speed_mps: f64,
    threads: i32,
    discharge_window_s: f64,
    run: Option<Run>,
    out: Outputs,
}

impl FeederLoadDem {
    /// A model on already loaded resources, with the start values of the variable table.
    pub fn with_resources(res: Arc<Resources>) -> Self {
        FeederLoadDem {
            res,
            speed_mps: 0.0,
            threads: 0,
            discharge_window_s: 1.0,
            run: None,
            out: Outputs::default(),
        }
    }

    /// The resources in use.
    pub fn resources(&self) -> &Resources {
        &self.res
    }

    /// Outputs at the last communication point.
    pub fn outputs(&self) -> Outputs {
        self.out
    }

    /// DEM time step [s] (after initialization).
    pub fn dem_time_step_s(&self) -> Option<f64> {
        self.run.as_ref().map(|r| r.dem.time_step_s())
    }

    fn sample(&mut self) -> Result<(), Error> {
        let Some(r) = self.run.as_mut() else {
            return Ok(());
        };
        let s = r.dem.take_sample().map_err(dem_err("DEM sample"))?;
        if !s.shear_belt_n.is_finite() {
            return Err(Error::Model(format!(
                "DEM shear force {} N at DEM time {} s",
                s.shear_belt_n, s.t_s
            )));
        }
        let t = s.t_s - r.t_switch_on_s;
        let m = s.discharged_kg - r.discharged_at_switch_on_kg;
        r.hist.push_back((t, m));
        // keep the newest sample at or before the window start, drop older ones
        let t_win = t - self.discharge_window_s;
        while r.hist.len() > 2 && r.hist[1].0 <= t_win {
            r.hist.pop_front();
        }
        let (t0, m0) = r.hist[0];
        let q_tph = if t - t0 > 0.05 {
            (m - m0) / (t - t0) * 3.6
        } else {
            0.0
        };
        self.out = Outputs {
            shear_force_n: s.shear_belt_n.max(0.0),
            shear_force_mean_n: s.shear_belt_n,
            gate_flow_tph: feeder_dem::run::gate_flow_kg_s(&r.dem) * 3.6,
            discharge_flow_tph: q_tph,
            discharged_kg: m,
            bed_height_m: s.bed_height_m,
            belt_load_n: s.fz_belt_n,
            dem_time_s: t,
            particles: i32::try_from(s.particles).unwrap_or(i32::MAX),
        };
        Ok(())
    }
}

impl CoSimModel for FeederLoadDem {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "FeederLoadDEM",
        description: "Belt feeder DEM (feeder_dem): horizontal shear force of the hopper \
                      material on the belt and the discharge, from the belt speed; starts from \
                      the settled fill in resources/fill.ckpt",
        guid: "{3e9d5a52-7c1b-4f0e-8d26-a4b7c9e01f35}",
        default_stop_time_s: 0.5,
        default_step_s: 2e-3,
        // ≈ 1200 DEM steps per simulated second, ≈ 10 s wall: a longer step is refused rather
        // than freezing the importer for minutes.
        max_step_s: 1.0,
        resource_files: &[],
        notes: "<h2>Model</h2>\n<p>The feeder DEM itself: the hopper, skirts and belt of the \
                scenario shipped in <code>resources/</code> with the calibrated coal as spheres \
                (Hertz–Mindlin contacts with rolling resistance), restored at initialization \
                from the settled fill in <code>resources/fill.ckpt</code>. Each communication \
                step runs whole DEM steps with the belt surface at the input speed and reports \
                the belt shear force (mean over the step), the gate and discharge mass flows, \
                the bed height and the vertical load on the belt.</p>\n\
                <h2>Assumptions and validity</h2>\n<ul><li>Starts at switch-on: the end of the \
                fill, belt at rest.</li><li>Steps shorter than one DEM step accumulate; steps \
                longer than 1 s are refused (about 10 s of wall time per simulated second at \
                the shipped scenario on two cores).</li><li>Size: the settled fill makes most of \
                the archive — every sphere's position, velocity, rotation and contact history \
                in double precision for a bit-exact restart, about 370 bytes per sphere, 250 \
                compressed. The default scenario's 38 k spheres give an 11.1 MB archive, above \
                the 10 MB of the FMI cross-check rules: shipping the fill is what makes \
                instantiation take milliseconds instead of the minutes the fill takes to \
                compute and settle. A scenario with fewer spheres (the soft-coal test scenario, \
                15.6 k) stays under 10 MB.</li></ul>\n\
                <h2>Reference data</h2>\n<p>The coal–steel friction is calibrated to the site's \
                belt shear of 90.89 kN (CV014 at the servo's target load); the capacities of \
                CV014, CV404 and CV013 were fitted while the model was chosen (docs/validation.md \
                of the feeder project).</p>",
        icon_rgb: 0x8d6e63,
    };

    fn variables() -> Vec<Variable<Self>> {
        vec![
            real_input(
                fmu::models::belt_load::BELT_SPEED,
                vr::BELT_SPEED,
                "m/s",
                0.0,
                Some(-5.0),
                Some(5.0),
                "Belt speed imposed on the DEM belt surface (conveyor velocity along +x, \
                 towards the head end) over the next step",
                |m: &Self| m.speed_mps,
                |m: &mut Self, x| {
                    m.speed_mps = x;
                    Ok(())
                },
            ),
            int_param(
                "dem_threads",
                vr::DEM_THREADS,
                0,
                Some(0),
                Some(256),
                "DEM worker threads; 0 = the scenario's dem.threads (default 2). The result \
                 does not depend on it beyond round-off",
                |m: &Self| m.threads,
                |m: &mut Self, x| {
                    m.threads = x;
                    Ok(())
                },
            ),
            real_param(
                "discharge_window_s",
                vr::DISCHARGE_WINDOW,
                "s",
                1.0,
                Some(0.01),
                Some(100.0),
                "Trailing window of discharge_mass_flow_tph (as feeder dem's discharge flow)",
                |m: &Self| m.discharge_window_s,
                |m: &mut Self, x| {
                    m.discharge_window_s = x;
                    Ok(())
                },
            ),
            real_output(
                fmu::models::belt_load::SHEAR_FORCE,
                vr::SHEAR_FORCE,
                "N",
                "Horizontal shear force of the material on the belt, resisting the belt motion, \
                 averaged over the DEM steps of the last communication step and clamped at 0 \
                 (the coupling force of feeder startup --fidelity dem)",
                |m: &Self| m.out.shear_force_n,
                vec![],
            ),
            real_output(
                "shear_force_mean_n",
                vr::SHEAR_FORCE_MEAN,
                "N",
                "The same shear force without the clamp (the DEM mean can dip below 0 at rest)",
                |m: &Self| m.out.shear_force_mean_n,
                vec![],
            ),
            real_output(
                "gate_mass_flow_tph",
                vr::GATE_FLOW,
                "t/h",
                "Mass flow through the slab 0.3-0.8 m past the gate, sum(m vx)/0.5 m, at the \
                 communication point (feeder dem's capacity)",
                |m: &Self| m.out.gate_flow_tph,
                vec![],
            ),
            real_output(
                "discharge_mass_flow_tph",
                vr::DISCHARGE_FLOW,
                "t/h",
                "Mass flow into the discharge region over the trailing discharge_window_s \
                 (0 until 0.05 s have passed)",
                |m: &Self| m.out.discharge_flow_tph,
                vec![],
            ),
            real_output(
                "discharged_mass_kg",
                vr::DISCHARGED_MASS,
                "kg",
                "Mass discharged since switch-on",
                |m: &Self| m.out.discharged_kg,
                vec![],
            ),
            real_output(
                "bed_height_m",
                vr::BED_HEIGHT,
                "m",
                "Bed height on the belt 0.3-0.8 m past the gate (90th percentile of particle tops)",
                |m: &Self| m.out.bed_height_m,
                vec![],
            ),
            real_output(
                "belt_vertical_load_n",
                vr::BELT_LOAD,
                "N",
                "Vertical load of the material on the belt (mean over the last step)",
                |m: &Self| m.out.belt_load_n,
                vec![],
            ),
            real_output(
                "dem_time_s",
                vr::DEM_TIME,
                "s",
                "DEM time since switch-on (whole DEM steps; follows the communication time \
                 within half a DEM step)",
                |m: &Self| m.out.dem_time_s,
                vec![],
            ),
            int_output(
                "particles",
                vr::PARTICLES,
                "Spheres in the DEM",
                |m: &Self| m.out.particles,
            ),
        ]
    }

    fn new(resources: Option<&Path>) -> Result<Self, Error> {
        let dir = resources.ok_or_else(|| {
            Error::Model(
                "FeederLoadDEM needs its resources/ folder (scenario.toml, fill.ckpt): the \
                 importer gave no resource location"
                    .into(),
            )
        })?;
        Ok(Self::with_resources(Arc::new(Resources::load(dir)?)))
    }

    fn duplicate(&self) -> Result<Self, Error> {
        Ok(FeederLoadDem {
            res: self.res.clone(),
            speed_mps: self.speed_mps,
            threads: self.threads,
            discharge_window_s: self.discharge_window_s,
            run: self.run.as_ref().map(Run::duplicate).transpose()?,
            out: self.out,
        })
    }

    fn exit_initialization(&mut self, start_time_s: f64) -> Result<(), Error> {
        let mut settings = self.res.settings.clone();
        if self.threads > 0 {
            settings.threads = self.threads as usize;
        }
        let mut dem = FeederDem::load(&self.res.checkpoint, &settings, self.res.law)
            .map_err(dem_err("restoring resources/fill.ckpt"))?;
        dem.set_belt_speed(self.speed_mps)
            .map_err(dem_err("belt speed"))?;
        let discharged = dem.mass_balance_kg().map_err(dem_err("mass balance"))?.1;
        self.run = Some(Run {
            t_switch_on_s: dem.time_s(),
            dem,
            start_time_s,
            discharged_at_switch_on_kg: discharged,
            hist: VecDeque::new(),
        });
        self.sample()
    }

    fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), Error> {
        let speed = self.speed_mps;
        let Some(r) = self.run.as_mut() else {
            return Err(Error::Model("doStep before initialization".into()));
        };
        r.dem.set_belt_speed(speed).map_err(dem_err("belt speed"))?;
        let target = r.t_switch_on_s + (t_s + h_s - r.start_time_s);
        let due = target - r.dem.time_s();
        if due < 0.5 * r.dem.time_step_s() {
            return Ok(());
        }
        r.dem.advance(due).map_err(dem_err("DEM step"))?;
        self.sample()
    }
}

impl CrossCheck for FeederLoadDem {
    fn case() -> Case {
        Case {
            stop_s: 0.4,
            step_s: 2e-3,
            // an output row per step: importers such as fmpy step at the output interval, and
            // the DEM's response to a ramp held over 10 ms differs from 2 ms by ~30 %
            output_interval_s: 2e-3,
            inputs: vec![Signal {
                name: fmu::models::belt_load::BELT_SPEED,
                vr: vr::BELT_SPEED,
                points: vec![(0.0, 0.0), (0.05, 0.0), (0.25, 0.5), (0.4, 0.5)],
            }],
            description: "From the settled fill at switch-on: the belt at rest for 50 ms, run \
                          up to 0.5 m/s over 0.2 s, then running: the shear force from the \
                          fill at rest through breakaway as the belt drags the material out, \
                          the vertical belt load, the gate flow and the bed height. The DEM \
                          runs with the scenario's worker threads (dem_threads at its start \
                          value 0); its force sums are in a fixed order, so the result does not \
                          depend on the thread count.",
            excluded: &[],
        }
    }
}

/// Writes the FMI cross-check folders of the DEM archives found in `fmu_dir`
/// ([`fmu::package::DEM_FMU`], [`fmu::package::DEM_FMU3`]) below `root`, each reference run
/// on the archive's own resources. Returns the folders; an archive that is not there is
/// skipped (`feeder fmu build` writes both).
pub fn write_cross_check(fmu_dir: &Path, root: &Path) -> Result<Vec<PathBuf>, Error> {
    let mut dirs = Vec::new();
    for (file, version) in [
        (fmu::package::DEM_FMU, FmiVersion::V2),
        (fmu::package::DEM_FMU3, FmiVersion::V3),
    ] {
        let archive = fmu_dir.join(file);
        if !archive.exists() {
            continue;
        }
        let t = FmuTarget::new::<FeederLoadDem>(file, fmu::package::DEM_CRATE, version);
        dirs.push(crosscheck::write_case_from_archive::<FeederLoadDem>(
            &t, &archive, root,
        )?);
    }
    Ok(dirs)
}

fmu::export_fmi2!(FeederLoadDem);
fmu::export_fmi3!(FeederLoadDem);

#[cfg(test)]
mod tests {
    use super::*;

    fn models() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models")
    }

    #[test]
    fn model_description_is_fmi2_cs_of_this_model() {
        let x = model_description();
        assert!(x.contains("fmiVersion=\"2.0\""), "{x}");
        assert!(x.contains(&format!("guid=\"{}\"", FeederLoadDem::INFO.guid)));
        assert!(x.contains("<CoSimulation modelIdentifier=\"FeederLoadDEM\""));
        for v in FeederLoadDem::variables() {
            assert!(x.contains(&format!("name=\"{}\"", v.name)), "{}", v.name);
        }
    }

    #[test]
    fn both_load_fmus_export_the_belt_load_interface() {
        use fmu::models::{LoadSurrogate, belt_load};
        use fmu::variable::Causality;
        fn port<M: CoSimModel>(name: &str) -> (u32, Causality) {
            let v = M::variables();
            let v = v.iter().find(|v| v.name == name).expect(name);
            (v.vr, v.causality)
        }
        for (name, vr, c) in [
            (
                belt_load::BELT_SPEED,
                belt_load::BELT_SPEED_VR,
                Causality::Input,
            ),
            (
                belt_load::SHEAR_FORCE,
                belt_load::SHEAR_FORCE_VR,
                Causality::Output,
            ),
        ] {
            assert_eq!(port::<FeederLoadDem>(name), (vr, c), "{name}");
            assert_eq!(port::<LoadSurrogate>(name), (vr, c), "{name}");
        }
    }

    #[test]
    fn no_resources_is_an_error_naming_them() {
        let e = FeederLoadDem::new(None).unwrap_err().to_string();
        assert!(e.contains("resources"), "{e}");
    }

    #[test]
    fn missing_files_are_errors_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let e = Resources::load(dir.path()).unwrap_err().to_string();
        assert!(e.contains(SCENARIO_FILE), "{e}");
        std::fs::copy(models().join("cv014.toml"), dir.path().join(SCENARIO_FILE)).unwrap();
        let e = Resources::load(dir.path()).unwrap_err().to_string();
        assert!(e.contains(FILL_INFO_FILE), "{e}");
    }

    #[test]
    fn a_fill_of_other_settings_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::copy(models().join("cv014.toml"), dir.path().join(SCENARIO_FILE)).unwrap();
        let info = FillInfo {
            fill_key: "0123456789abcdef".into(),
            scenario: "test".into(),
            friction_source: "test".into(),
            friction: [0.5, 0.4, 0.6, 0.1],
            particles: 10,
            t_switch_on_s: 10.0,
            time_step_s: 1e-3,
        };
        std::fs::write(
            dir.path().join(FILL_INFO_FILE),
            toml::to_string(&info).unwrap(),
        )
        .unwrap();
        let e = Resources::load(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("0123456789abcdef") && e.contains("rebuild"),
            "{e}"
        );
    }
}
