//! `FeederLoadSurrogate`: the hopper's horizontal shear force on the belt from a table of
//! force against belt speed and acceleration (`models/load_surrogate.toml`).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Deserialize;

use crate::Error;
use crate::model::{CoSimModel, ModelInfo};
use crate::variable::{
    Access, Causality, Variability, Variable, bool_param, real_input, real_output,
};

/// File name of the table in `models/` and in the FMU's `resources/`.
pub const TABLE_FILE: &str = "load_surrogate.toml";

/// The table shipped with the source (used when the importer gives no resources folder).
pub const BUILTIN_TABLE: &str = include_str!("../../../../models/load_surrogate.toml");

/// Value references of `FeederLoadSurrogate`.
pub mod vr {
    /// Input: belt speed [m/s] ([`super::super::belt_load`]).
    pub const BELT_SPEED: u32 = super::super::belt_load::BELT_SPEED_VR;
    /// Parameter (tunable): multiplier on the table force [1].
    pub const SCALE: u32 = 2;
    /// Parameter: time constant of the acceleration filter [s].
    pub const ACCEL_FILTER_TIME: u32 = 3;
    /// Parameter: look up the acceleration column (else acceleration 0).
    pub const USE_ACCELERATION: u32 = 4;
    /// Output: shear force [N] ([`super::super::belt_load`]).
    pub const SHEAR_FORCE: u32 = super::super::belt_load::SHEAR_FORCE_VR;
    /// Output: belt acceleration estimated from the speed history [m/s²].
    pub const BELT_ACCEL: u32 = 11;
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TableFile {
    label: String,
    dynamic_shear_kn: f64,
    breakaway_factor: f64,
    breakaway_speed_mps: f64,
    speed_mps: Vec<f64>,
    accel_mps2: Vec<f64>,
    force_kn: Vec<Vec<f64>>,
}

/// Shear force table, validated: strictly increasing finite axes, finite non-negative forces.
#[derive(Debug, Clone, PartialEq)]
pub struct ShearTable {
    /// What the table is (placeholder or DEM-calibrated), from the file.
    pub label: String,
    /// Documented dynamic level [N] (metadata; the lookup uses the grid).
    pub dynamic_shear_n: f64,
    /// Documented breakaway factor (metadata).
    pub breakaway_factor: f64,
    /// Speed axis [m/s].
    pub speed_mps: Vec<f64>,
    /// Acceleration axis [m/s²].
    pub accel_mps2: Vec<f64>,
    /// Force grid [N], `force_n[i][j]` at `speed_mps[i]`, `accel_mps2[j]`.
    pub force_n: Vec<Vec<f64>>,
}

fn check_axis(file: &str, name: &str, a: &[f64]) -> Result<(), Error> {
    let bad = |why: String| Error::Table(format!("{file}: {name}: {why}"));
    if a.is_empty() {
        return Err(bad("must not be empty".into()));
    }
    if let Some(x) = a.iter().find(|x| !x.is_finite()) {
        return Err(bad(format!("{x} is not finite")));
    }
    if let Some(w) = a.windows(2).find(|w| w[1] <= w[0]) {
        return Err(bad(format!(
            "must increase strictly ({} then {})",
            w[0], w[1]
        )));
    }
    Ok(())
}

impl ShearTable {
    /// Parses and validates a table; `file` names the source in error messages.
    pub fn parse(text: &str, file: &str) -> Result<Self, Error> {
        let t: TableFile = toml::from_str(text).map_err(|e| Error::Parse {
            file: file.to_owned(),
            msg: e.to_string(),
        })?;
        check_axis(file, "speed_mps", &t.speed_mps)?;
        check_axis(file, "accel_mps2", &t.accel_mps2)?;
        if t.force_kn.len() != t.speed_mps.len() {
            return Err(Error::Table(format!(
                "{file}: force_kn has {} rows, speed_mps has {} points",
                t.force_kn.len(),
                t.speed_mps.len()
            )));
        }
        for (i, row) in t.force_kn.iter().enumerate() {
            if row.len() != t.accel_mps2.len() {
                return Err(Error::Table(format!(
                    "{file}: force_kn[{i}] has {} values, accel_mps2 has {} points",
                    row.len(),
                    t.accel_mps2.len()
                )));
            }
            if let Some(x) = row.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
                return Err(Error::Table(format!(
                    "{file}: force_kn[{i}] contains {x}: forces must be finite and >= 0"
                )));
            }
        }
        for (name, x) in [
            ("dynamic_shear_kn", t.dynamic_shear_kn),
            ("breakaway_factor", t.breakaway_factor),
            ("breakaway_speed_mps", t.breakaway_speed_mps),
        ] {
            if !(x.is_finite() && x >= 0.0) {
                return Err(Error::Table(format!(
                    "{file}: {name} = {x} must be finite and >= 0"
                )));
            }
        }
        Ok(ShearTable {
            label: t.label,
            dynamic_shear_n: t.dynamic_shear_kn * 1e3,
            breakaway_factor: t.breakaway_factor,
            speed_mps: t.speed_mps,
            accel_mps2: t.accel_mps2,
            force_n: t
                .force_kn
                .into_iter()
                .map(|r| r.into_iter().map(|x| x * 1e3).collect())
                .collect(),
        })
    }

    /// The table compiled into the library (`models/load_surrogate.toml`).
    pub fn builtin() -> Result<Self, Error> {
        Self::parse(BUILTIN_TABLE, "models/load_surrogate.toml (built in)")
    }

    /// Reads `path`.
    pub fn load(path: &Path) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::Io {
            path: path.to_path_buf(),
            source: e,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Shear force [N] at belt speed `v` [m/s] (|v| is used) and acceleration `a` [m/s²]:
    /// bilinear interpolation, constant beyond the axes.
    pub fn force_n(&self, v_mps: f64, a_mps2: f64) -> f64 {
        let (i0, i1, wi) = bracket(&self.speed_mps, v_mps.abs());
        let (j0, j1, wj) = bracket(&self.accel_mps2, a_mps2);
        let f = &self.force_n;
        let lo = f[i0][j0] * (1.0 - wj) + f[i0][j1] * wj;
        let hi = f[i1][j0] * (1.0 - wj) + f[i1][j1] * wj;
        lo * (1.0 - wi) + hi * wi
    }
}

/// Indices and weight of `x` on a strictly increasing axis, clamped to the ends.
fn bracket(axis: &[f64], x: f64) -> (usize, usize, f64) {
    let n = axis.len();
    if n == 1 || x <= axis[0] || x.is_nan() {
        return (0, 0, 0.0);
    }
    if x >= axis[n - 1] {
        return (n - 1, n - 1, 0.0);
    }
    let k = axis.partition_point(|&a| a <= x); // axis[k-1] <= x < axis[k]
    let (a0, a1) = (axis[k - 1], axis[k]);
    (k - 1, k, (x - a0) / (a1 - a0))
}

/// The surrogate load model.
#[derive(Debug, Clone)]
pub struct LoadSurrogate {
    table: Arc<ShearTable>,
    /// Table file used (for messages).
    pub source: PathBuf,
    speed_mps: f64,
    scale: f64,
    accel_filter_time_s: f64,
    use_acceleration: bool,
    accel_mps2: f64,
    prev_speed: Option<(f64, f64)>,
}

impl LoadSurrogate {
    /// A surrogate on `table` with the default settings of the variable table.
    pub fn with_table(table: ShearTable, source: PathBuf) -> Self {
        LoadSurrogate {
            table: Arc::new(table),
            source,
            speed_mps: 0.0,
            scale: 1.0,
            accel_filter_time_s: 0.02,
            use_acceleration: true,
            accel_mps2: 0.0,
            prev_speed: None,
        }
    }

    /// The table in use.
    pub fn table(&self) -> &ShearTable {
        &self.table
    }

    /// Current shear force output [N] (direct feedthrough of the speed input).
    pub fn shear_force_n(&self) -> f64 {
        let a = if self.use_acceleration {
            self.accel_mps2
        } else {
            0.0
        };
        self.scale * self.table.force_n(self.speed_mps, a)
    }
}

impl CoSimModel for LoadSurrogate {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "FeederLoadSurrogate",
        description: "Hopper shear force on the feeder belt against belt speed and acceleration \
                      (table in resources/load_surrogate.toml)",
        guid: "{6b1f2c0e-3d7a-4e55-9a41-5c2f0d8e7a11}",
        default_stop_time_s: 10.0,
        default_step_s: 1e-3,
        max_step_s: 1e9,
        resource_files: &[TABLE_FILE],
        notes: "<h2>Model</h2>\n<p>The horizontal shear force of the hopper material on the \
                feeder belt as a table of force against belt speed and belt acceleration, \
                interpolated bilinearly (<code>resources/load_surrogate.toml</code>). The table \
                is the start-up of the feeder DEM of CV014 (<code>feeder calibrate \
                --write-surrogate</code>), whose coal friction is calibrated to the shear force \
                back-calculated from the site, 90.89 kN at the servo's target load. The \
                acceleration is estimated from the speed history with a first-order filter.</p>\n\
                <h2>Assumptions and validity</h2>\n<ul><li>A full hopper at the scenario's fill; \
                the force depends on the present speed and acceleration only (no memory of the \
                bed's history beyond the filter).</li><li>Outside the table's speed and \
                acceleration range the force is held at the nearest edge.</li><li><code>scale</code> \
                multiplies the whole table (another fill level or material, to first order).</li></ul>\n\
                <h2>Reference data</h2>\n<p>The steady force is the DEM's, calibrated to the site's \
                90.89 kN; coupled to FeederDrive it gives the start-up current of \
                <code>feeder startup</code>, compared there with the site's 132 A running \
                current.</p>",
        icon_rgb: 0x2e7d32,
    };

    fn variables() -> Vec<Variable<Self>> {
        vec![
            real_input(
                super::belt_load::BELT_SPEED,
                vr::BELT_SPEED,
                "m/s",
                0.0,
                Some(-20.0),
                Some(20.0),
                "Belt speed; the table is looked up at |speed|",
                |m: &Self| m.speed_mps,
                |m: &mut Self, x| {
                    m.speed_mps = x;
                    Ok(())
                },
            ),
            Variable {
                name: "scale",
                vr: vr::SCALE,
                causality: Causality::Parameter,
                variability: Variability::Tunable,
                description: "Multiplier on the table force (1 = table as shipped)".into(),
                access: Access::Real {
                    get: Arc::new(|m: &Self| m.scale),
                    set: Some(Arc::new(|m: &mut Self, x| {
                        m.scale = x;
                        Ok(())
                    })),
                    start: Some(1.0),
                    unit: "1",
                    min: Some(0.0),
                    max: Some(10.0),
                },
                depends_on: vec![],
            },
            crate::variable::real_param(
                "accel_filter_time_s",
                vr::ACCEL_FILTER_TIME,
                "s",
                0.02,
                Some(0.0),
                Some(10.0),
                "Time constant of the first-order filter on the acceleration estimated from \
                 the speed inputs of successive steps (0 = unfiltered)",
                |m: &Self| m.accel_filter_time_s,
                |m: &mut Self, x| {
                    m.accel_filter_time_s = x;
                    Ok(())
                },
            ),
            bool_param(
                "use_acceleration",
                vr::USE_ACCELERATION,
                true,
                "Look the table up at the estimated acceleration (false: at 0 m/s2)",
                |m: &Self| m.use_acceleration,
                |m: &mut Self, x| {
                    m.use_acceleration = x;
                    Ok(())
                },
            ),
            real_output(
                super::belt_load::SHEAR_FORCE,
                vr::SHEAR_FORCE,
                "N",
                "Horizontal shear force of the hopper load on the belt, a magnitude resisting \
                 the belt motion (breakaway level at standstill)",
                |m: &Self| m.shear_force_n(),
                vec![vr::BELT_SPEED],
            ),
            real_output(
                "belt_accel_mps2",
                vr::BELT_ACCEL,
                "m/s2",
                "Belt acceleration estimated from the speed inputs of successive steps (filtered)",
                |m: &Self| m.accel_mps2,
                vec![],
            ),
        ]
    }

    fn new(resources: Option<&Path>) -> Result<Self, Error> {
        match resources {
            Some(dir) => {
                let p = dir.join(TABLE_FILE);
                Ok(Self::with_table(ShearTable::load(&p)?, p))
            }
            None => Ok(Self::with_table(
                ShearTable::builtin()?,
                PathBuf::from("models/load_surrogate.toml (built in)"),
            )),
        }
    }

    fn duplicate(&self) -> Result<Self, Error> {
        Ok(self.clone())
    }

    fn exit_initialization(&mut self, start_time_s: f64) -> Result<(), Error> {
        self.accel_mps2 = 0.0;
        self.prev_speed = Some((start_time_s, self.speed_mps));
        Ok(())
    }

    /// Updates the acceleration estimate from the speed input at the start of this step and
    /// the one at the start of the previous step (backward difference), filtered with
    /// `a += (a_raw − a)·h/(τ + h)` (implicit Euler of a first-order lag, stable for any h).
    fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), Error> {
        if let Some((t0, v0)) = self.prev_speed {
            let dt = t_s - t0;
            if dt > 0.0 {
                let a_raw = (self.speed_mps - v0) / dt;
                let w = dt / (self.accel_filter_time_s + dt);
                self.accel_mps2 += (a_raw - self.accel_mps2) * w;
            }
        }
        self.prev_speed = Some((t_s, self.speed_mps));
        let _ = h_s;
        Ok(())
    }
}

/// The shipped `models/load_surrogate.toml`, read for the tests independently of
/// [`ShearTable::parse`] (plain TOML values), so that they check the physics against whatever
/// curve is shipped (the site-level placeholder or a DEM-calibrated one) instead of its
/// numbers.
#[cfg(test)]
pub(crate) mod shipped {
    /// Full belt speed of CV014 [m/s] (reference-data §1: 0.7 m/s).
    pub const FULL_SPEED_MPS: f64 = 0.7;

    /// The raw table, forces in N.
    pub struct Raw {
        pub label: String,
        pub dynamic_shear_n: f64,
        pub breakaway_factor: f64,
        pub speed_mps: Vec<f64>,
        pub accel_mps2: Vec<f64>,
        pub force_n: Vec<Vec<f64>>,
    }

    /// Reads the file from the source tree.
    pub fn raw() -> Raw {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../models/load_surrogate.toml"
        );
        let text = std::fs::read_to_string(path).unwrap();
        let t: toml::Table = toml::from_str(&text).unwrap();
        let num = |v: &toml::Value| {
            v.as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .unwrap()
        };
        let list = |k: &str| -> Vec<f64> { t[k].as_array().unwrap().iter().map(num).collect() };
        Raw {
            label: t["label"].as_str().unwrap().to_owned(),
            dynamic_shear_n: num(&t["dynamic_shear_kn"]) * 1e3,
            breakaway_factor: num(&t["breakaway_factor"]),
            speed_mps: list("speed_mps"),
            accel_mps2: list("accel_mps2"),
            force_n: t["force_kn"]
                .as_array()
                .unwrap()
                .iter()
                .map(|r| r.as_array().unwrap().iter().map(|x| num(x) * 1e3).collect())
                .collect(),
        }
    }

    impl Raw {
        /// The grid value at speed `v` and acceleration `a`, both grid points of the file
        /// (panics otherwise: the test then needs another point).
        pub fn at(&self, v: f64, a: f64) -> f64 {
            let i = self.speed_mps.iter().position(|&x| x == v);
            let j = self.accel_mps2.iter().position(|&x| x == a);
            match (i, j) {
                (Some(i), Some(j)) => self.force_n[i][j],
                _ => panic!("({v} m/s, {a} m/s2) is not a grid point of load_surrogate.toml"),
            }
        }

        /// Force while the belt runs at full speed, not accelerating [N].
        pub fn running_n(&self) -> f64 {
            self.at(FULL_SPEED_MPS, 0.0)
        }

        /// Force at standstill, not accelerating [N].
        pub fn standstill_n(&self) -> f64 {
            self.at(0.0, 0.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::shipped::{FULL_SPEED_MPS, raw};
    use super::*;

    #[test]
    fn builtin_table_interpolates_the_shipped_grid() {
        let t = ShearTable::builtin().unwrap();
        let r = raw();
        assert_eq!(t.label, r.label);
        let (sp, ac, f) = (&r.speed_mps, &r.accel_mps2, &r.force_n);
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * y.abs().max(1.0);
        for (i, &v) in sp.iter().enumerate() {
            for (j, &a) in ac.iter().enumerate() {
                // grid points: the file's values (kN → N)
                assert!(close(t.force_n(v, a), f[i][j]), "({v}, {a})");
                // |v| for a belt running backwards
                assert!(close(t.force_n(-v, a), f[i][j]), "({v}, {a})");
                // bilinear: at the centre of a cell, the mean of its four corners
                if i + 1 < sp.len() && j + 1 < ac.len() {
                    let (vm, am) = ((v + sp[i + 1]) / 2.0, (a + ac[j + 1]) / 2.0);
                    let mean = (f[i][j] + f[i + 1][j] + f[i][j + 1] + f[i + 1][j + 1]) / 4.0;
                    assert!(close(t.force_n(vm, am), mean), "({vm}, {am})");
                }
            }
        }
        // beyond the axes: the edge values
        let (n, m) = (sp.len() - 1, ac.len() - 1);
        let v_hi = sp[n] + 5.0;
        assert!(close(t.force_n(v_hi, ac[m] + 3.0), f[n][m]));
        assert!(close(t.force_n(v_hi, ac[0] - 3.0), f[n][0]));
    }

    #[test]
    fn shipped_table_levels_agree_with_its_documented_metadata() {
        // the file's dynamic level is its force at full speed and its breakaway factor the
        // standstill force over it (written with 3 decimals in kN and 4 for the factor)
        let r = raw();
        assert!(!r.label.is_empty());
        assert!(
            r.dynamic_shear_n > 0.0,
            "a running belt under a full hopper carries shear"
        );
        let running = r.running_n();
        assert!(
            (running - r.dynamic_shear_n).abs() <= 0.5,
            "{running} N at {FULL_SPEED_MPS} m/s vs dynamic_shear_kn"
        );
        let standstill = r.standstill_n();
        let tol = 1e-4 * r.dynamic_shear_n + 1.0;
        assert!(
            (standstill - r.breakaway_factor * r.dynamic_shear_n).abs() <= tol,
            "{standstill} N at rest vs breakaway_factor × dynamic"
        );
        // speeds at and above full speed are the steady plateau
        for &v in r.speed_mps.iter().filter(|&&v| v >= FULL_SPEED_MPS) {
            let x = r.at(v, 0.0);
            assert!((x - r.dynamic_shear_n).abs() <= 0.5, "{v} m/s: {x} N");
        }
    }

    #[test]
    fn interpolation_is_bilinear_and_clamped() {
        let text = r#"
            label = "t"
            dynamic_shear_kn = 1.0
            breakaway_factor = 1.0
            breakaway_speed_mps = 0.0
            speed_mps = [0.0, 1.0]
            accel_mps2 = [0.0, 2.0]
            force_kn = [[0.0, 2.0], [10.0, 12.0]]
        "#;
        let t = ShearTable::parse(text, "t.toml").unwrap();
        // f(v, a) = 10 v + a  [kN]
        for (v, a) in [(0.5, 1.0), (0.25, 0.5), (0.9, 1.9)] {
            assert!((t.force_n(v, a) - (10.0 * v + a) * 1e3).abs() < 1e-6);
        }
        assert!((t.force_n(-0.5, 1.0) - 6e3).abs() < 1e-6, "|v| used");
        assert!((t.force_n(5.0, 9.0) - 12e3).abs() < 1e-6, "clamped");
    }

    #[test]
    fn bad_tables_are_errors_naming_the_field() {
        let base = |speed: &str, force: &str| {
            format!(
                "label='x'\ndynamic_shear_kn=1\nbreakaway_factor=1\nbreakaway_speed_mps=0\n\
                 speed_mps={speed}\naccel_mps2=[0.0]\nforce_kn={force}\n"
            )
        };
        let e = ShearTable::parse(&base("[1.0, 0.5]", "[[1.0],[1.0]]"), "f.toml").unwrap_err();
        assert!(e.to_string().contains("speed_mps"), "{e}");
        let e = ShearTable::parse(&base("[0.0, 1.0]", "[[1.0]]"), "f.toml").unwrap_err();
        assert!(e.to_string().contains("force_kn"), "{e}");
        let e = ShearTable::parse(&base("[0.0]", "[[-1.0]]"), "f.toml").unwrap_err();
        assert!(e.to_string().contains("force_kn[0]"), "{e}");
        let e = ShearTable::parse("label = 3", "f.toml").unwrap_err();
        assert!(e.to_string().contains("f.toml"), "{e}");
    }

    #[test]
    fn acceleration_estimate_follows_a_ramp() {
        let mut m = LoadSurrogate::new(None).unwrap();
        m.accel_filter_time_s = 0.0;
        m.exit_initialization(0.0).unwrap();
        let h = 1e-3;
        for k in 0..200 {
            let t = k as f64 * h;
            m.speed_mps = 0.5 * t; // 0.5 m/s²
            m.do_step(t, h).unwrap();
        }
        assert!((m.accel_mps2 - 0.5).abs() < 1e-9);
    }
}
