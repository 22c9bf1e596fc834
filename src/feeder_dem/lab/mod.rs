//! DEM laboratory tests of the feeder's own particles (the multi-target calibration's
//! measurements): the same spheres, stiffness and friction as a `feeder dem` run, put through
//! the bulk-solids tests the case study's laboratory made on the coal (seed 7.1, SPEC §2)
//! and the DEM test the seed proposes for μs and μr (seed 10.2.2, Fig 24):
//!
//! - poured bulk density (seed 7.1.1) against ρe = 900 kg/m³ (in hopper) / 860 (site);
//! - angle of repose of a poured heap against φr = 38°;
//! - tilting plate (seed 10.2.2, Fig 24): the angle at which a bed slides off steel / rubber;
//! - Jenike shear cell (seed 7.1.2): effective angle of internal friction δ = 57° (coal on
//!   coal) and wall friction angle φw = 46° (coal on a steel liner plate).
//!
//! Every test returns [`LabFigure`]s: the DEM value beside the laboratory's, printed by
//! [`figure_table`].

pub mod shear_cell;

use serde::Serialize;

use super::config::{DemSettings, Friction};

/// The particles and contact law every laboratory test uses: the feeder run's shear-zone
/// (fine) particles with its stiffness, time step fraction and friction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LabMaterial {
    /// Nominal sphere radius \[m\] (the scenario's `fine_radius_m`).
    pub radius_m: f64,
    /// Relative radius spread (uniform ±).
    pub radius_spread: f64,
    /// 3-sphere clumps instead of spheres (`fine_particles = "clumps"`).
    pub clumps: bool,
    /// Coal shear modulus G \[Pa\].
    pub coal_shear_modulus_pa: f64,
    /// Δt as a fraction of the Rayleigh time.
    pub time_step_fraction: f64,
    /// Friction coefficients (μs coal–coal, coal–steel, coal–rubber, μr).
    pub friction: Friction,
    /// Worker threads.
    pub threads: usize,
    /// Seed of the random packing.
    pub seed: u64,
}

impl LabMaterial {
    /// The fine particles and the friction of a resolved feeder DEM setting.
    pub fn from_settings(st: &DemSettings) -> Self {
        Self {
            radius_m: st.fine_radius_m,
            radius_spread: st.radius_spread,
            clumps: st.fine_clumps,
            coal_shear_modulus_pa: st.coal_shear_modulus_pa,
            time_step_fraction: st.time_step_fraction,
            friction: st.friction,
            threads: st.threads,
            seed: st.fill_seed,
        }
    }

    /// The same particles with another friction.
    pub fn with_friction(self, friction: Friction) -> Self {
        Self { friction, ..self }
    }
}

/// One measured property of the DEM material beside the laboratory's value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LabFigure {
    /// Test name, e.g. "angle of repose".
    pub test: String,
    /// Quantity, e.g. "φr".
    pub quantity: String,
    /// Unit as printed, e.g. "deg", "kg/m³".
    pub unit: String,
    /// DEM value.
    pub dem: f64,
    /// Standard error or spread of the DEM value (same unit), if measured.
    pub dem_se: Option<f64>,
    /// Laboratory / case-study value, if the case study gives one.
    pub lab: Option<f64>,
    /// Where the laboratory value comes from (seed section / SPEC).
    pub lab_source: String,
    /// How the DEM value was obtained (particles, stress level, window).
    pub detail: String,
}

impl LabFigure {
    /// DEM − lab, and the relative difference in percent (None without a lab value).
    pub fn difference(&self) -> Option<(f64, f64)> {
        self.lab.map(|l| {
            (
                self.dem - l,
                100.0 * (self.dem - l) / l.abs().max(f64::MIN_POSITIVE),
            )
        })
    }
}

/// The figures as a text table: test, quantity, DEM (± SE), lab, difference, source.
pub fn figure_table(figures: &[LabFigure]) -> String {
    let mut s = format!(
        "{:<34} {:<10} {:>16} {:>10} {:>18}  {}\n",
        "test", "quantity", "DEM", "lab", "DEM − lab", "lab source"
    );
    for f in figures {
        let dem = match f.dem_se {
            Some(se) => format!("{:.2} ± {:.2}", f.dem, se),
            None => format!("{:.2}", f.dem),
        };
        let lab = f.lab.map_or("—".to_string(), |l| format!("{l:.2}"));
        let diff = f
            .difference()
            .map_or("—".to_string(), |(d, p)| format!("{d:+.2} ({p:+.1} %)"));
        s += &format!(
            "{:<34} {:<10} {:>16} {:>10} {:>18}  {}\n",
            f.test,
            format!("{} [{}]", f.quantity, f.unit),
            dem,
            lab,
            diff,
            f.lab_source
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn difference_and_table() {
        let f = LabFigure {
            test: "angle of repose".into(),
            quantity: "φr".into(),
            unit: "deg".into(),
            dem: 41.8,
            dem_se: Some(1.2),
            lab: Some(38.0),
            lab_source: "seed 8.2".into(),
            detail: String::new(),
        };
        let (d, p) = f.difference().unwrap();
        assert!((d - 3.8).abs() < 1e-12 && (p - 10.0).abs() < 1e-9);
        let t = figure_table(&[f]);
        assert!(t.contains("41.80 ± 1.20") && t.contains("+3.80 (+10.0 %)"));
    }
}
