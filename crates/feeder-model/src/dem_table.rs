//! The `[dem]` table of a scenario file as written (every key optional, SI units in the
//! names) and its range checks, which the scenario's validation runs; the feeder DEM
//! (`feeder_dem::DemSettings`) resolves it into settings with the documented defaults.

use serde::{Deserialize, Serialize};

/// The `[dem] fine_particles` values: spheres and the three clump shapes of the feeder DEM
/// (`feeder_dem::FineShape`, whose keys are these).
pub const FINE_PARTICLE_KEYS: [&str; 4] = ["spheres", "clumps", "tetra-clumps", "rod-clumps"];

/// `[dem]` as written in the scenario file (all keys optional, SI units in the names).
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DemTable {
    /// Fidelity preset: "standard" (default, ≤ 10 min on 2 cores) or "high".
    pub fidelity: Option<String>,
    /// Hopper outlet length along the belt Lh \[m\] (default: `hopper.length_m`, else 8.72).
    pub hopper_length_m: Option<f64>,
    /// Hopper wall half-angle α \[deg\] (default: `hopper.half_angle_deg`, else 30).
    pub half_angle_deg: Option<f64>,
    /// Belt length modelled \[m\] (default: `feeder.length_m`, else 16).
    pub belt_length_m: Option<f64>,
    /// Belt width \[m\] (default: `feeder.belt_width_m`, else 2.5).
    pub belt_width_m: Option<f64>,
    /// Belt from the tail end to the hopper back wall \[m\] (default 1.0, assumed).
    pub tail_clearance_m: Option<f64>,
    /// Height of the hopper side-wall bottom edge to the belt outside the modified zone \[m\]
    /// (default: `outlet.side_height_m`).
    pub unmodified_side_height_m: Option<f64>,
    /// Length of the seed 9.2 modification (hopper cut from the front edge backwards) \[m\]
    /// (default 0: no modification). In the modified zone the side edge is at
    /// `outlet.side_height_m`.
    pub modification_length_m: Option<f64>,
    /// Height of the skirt plates downstream of the front gate \[m\] (default front height + 0.3).
    pub downstream_skirt_height_m: Option<f64>,
    /// Distance from the front gate to the discharge measurement plane \[m\] (default 2.5).
    pub discharge_distance_m: Option<f64>,
    /// Height of material modelled above the hopper outlet (the slice under the overburden
    /// boundary) \[m\] (default 1.0).
    pub slice_height_m: Option<f64>,
    /// Thickness of the fine-particle layer above the hopper outlet \[m\] (default 0.3).
    pub fine_layer_m: Option<f64>,
    /// Radius of the fine particles (shear zone) \[m\] (standard 0.05, high 0.04).
    pub fine_radius_m: Option<f64>,
    /// Radius of the coarse particles above them (seed 10.4) \[m\] (standard 0.08, high 0.06).
    pub coarse_radius_m: Option<f64>,
    /// Relative spread of the radii (uniform ±) (default 0.1).
    pub radius_spread: Option<f64>,
    /// Overburden on the slice: "roberts" (Roberts/AS 3774 corrected pressure at the lid
    /// level, default), "roberts-seed-literal", "none", "full-hopper" (the outlet servo's
    /// target is the outlet load of the coarse full-hopper DEM at rest).
    pub overburden: Option<String>,
    /// Multiplier on the overburden pressure (default 1).
    pub overburden_factor: Option<f64>,
    /// Where the Roberts pressure is imposed: "lid" (pv at the lid width applied by the lid;
    /// the slice may arch onto the walls) or "outlet" (the lid pressure is servoed so the
    /// force through the outlet plane is pv(wo)·wo·Lh × factor at the DEM's outlet width wo, at
    /// rest and in flow; Method 2's Vf = pvod·BF·Lh at the front width BF; default "lid").
    pub overburden_at: Option<String>,
    /// Fine (shear-zone) particles: "spheres" (default), "clumps" (rigid 3-sphere clumps,
    /// sphere radius = fine_radius_m, centres on a triangle of circumradius 0.5 × radius),
    /// "tetra-clumps" (4 spheres on a tetrahedron of circumradius 0.75 × radius) or
    /// "rod-clumps" (3 spheres in a line, 1 radius apart); seed Fig 30 recommends composite
    /// particles for coal ([`FINE_PARTICLE_KEYS`]).
    pub fine_particles: Option<String>,
    /// Time step as a fraction of the Rayleigh time of the fine particles (default 0.15).
    pub time_step_fraction: Option<f64>,
    /// Coal shear modulus G \[Pa\] (default 1e6, the seed's "optimised" value, reference-data §6;
    /// the data-sheet value is 2e9). The Rayleigh time step scales with 1/√G.
    pub coal_shear_modulus_pa: Option<f64>,
    /// Fill and settle time \[s\] (seed: 10).
    pub fill_time_s: Option<f64>,
    /// Belt ramp time 0 → full speed \[s\] (seed: 4).
    pub ramp_time_s: Option<f64>,
    /// Steady running after the ramp \[s\] (default 6).
    pub steady_time_s: Option<f64>,
    /// Coal–coal static friction μs (default 0.55; calibrated value in the calibration file).
    pub mu_s_coal_coal: Option<f64>,
    /// Coal–steel static friction μs (default 0.45).
    pub mu_s_coal_steel: Option<f64>,
    /// Coal–rubber static friction μs (default 0.6).
    pub mu_s_coal_rubber: Option<f64>,
    /// Rolling friction μr, all coal pairs (default 0.15).
    pub mu_r: Option<f64>,
    /// Calibration file (relative to the scenario) whose friction values override the ones
    /// above when it exists (default "dem_calibration.toml"; "" to disable).
    pub calibration_file: Option<String>,
    /// Coefficients `feeder calibrate` holds at the values above while it scales the others
    /// to the site shear (default none: μ = s × base for all four). Names: "mu_s_coal_coal",
    /// "mu_s_coal_steel", "mu_s_coal_rubber", "mu_r" — e.g. `["mu_s_coal_steel"]` with the
    /// coal–steel μs set from the lab's wall friction.
    pub calibration_held: Option<Vec<String>>,
    /// The force `feeder calibrate` matches to the site shear when `--match` is not given:
    /// "plateau" (default), "peak" or "target-load" (the plateau at the outlet servo's
    /// target load; needs `overburden_at = "outlet"`). The calibration's own setting, so a
    /// re-fit or a continued search of its file matches what its runs were fitted to. Not
    /// part of a run's settings (the runs are the same whatever is matched).
    pub calibration_match: Option<String>,
    /// Write a VTK snapshot every this many seconds of simulated time (default 0.5; 0 = off).
    pub vtk_interval_s: Option<f64>,
    /// Output sample interval \[s\] (default 0.01).
    pub sample_interval_s: Option<f64>,
    /// Worker threads (default 2; 0 = rayon's global pool).
    pub threads: Option<usize>,
    /// Seed of the fill's lattice jitter and radii (default the fixed seed every earlier
    /// fill used): another seed gives an independent packing of the same settings, for
    /// replicate runs.
    pub fill_seed: Option<u64>,
    /// Resupply the slice from above during the belt run (default false): whenever a lid
    /// segment has descended one particle layer below its height at belt start, a
    /// layer of particles of the fill's size there is inserted under it and the segment carries on one layer
    /// higher — the hopper above feeding the slice instead of the lid following the
    /// material down until the slice runs out.
    pub resupply: Option<bool>,
    /// Solid (particle) density of the coal spheres ρp \[kg/m³\] (default: the data sheet's
    /// 1357, seed Table 12 — `feeder_dem::COAL_PARTICLE_DENSITY_KG_M3`). A stated value is the
    /// usual DEM calibration of the bulk density (EDEM/LIGGGHTS practice): ρp chosen so that
    /// the spheres' poured bulk density (`feeder lab --tests density`) is the lab's, when
    /// near-monosized spheres cannot reach the coal's solid fraction. It changes the particle
    /// mass (and the Rayleigh time step ∝ √ρp), nothing else.
    pub particle_density_kg_m3: Option<f64>,
    /// Cohesion of moist coal, coal–coal contacts: the energy density k \[J/m³\] of the
    /// linear cohesion model the seed's EDEM offers (reference-data §6: attractive normal force F = k·A,
    /// A the overlap area; default 0 = cohesionless). The walls get none. A value should come
    /// from the laboratory tests (`feeder lab --tests repose,shear --cohesion K` beside the
    /// lab's φr 38°, δ 57°), not from the site shear, with the zero-load overlap `feeder lab`
    /// prints kept below ≈ 5 % of R (docs/lab.md, "Cohesion").
    pub cohesion_energy_density_j_m3: Option<f64>,
    /// Top the slice up during the fill (default false): the lattice fill places one particle
    /// per lattice point of the largest diameter, so a broad `radius_spread` alone inserts
    /// less volume and the bed settles far below the top of the slice. With the top-up, rounds
    /// in the first half of the fill each refill the space the settling left above the bed on
    /// the same lattice once it has come to rest (lids held at the top of the slice meanwhile;
    /// `feeder_dem::model::top_up`); the second half settles under the overburden.
    pub fill_top_up: Option<bool>,
    /// Width at which the outlet servo takes its load, pv(b)·b·Lh × `overburden_factor` \[m\]
    /// (`overburden_at = "outlet"`; default: the DEM's outlet width wo). Roberts' Method 2
    /// takes pvod and Vf = pvod·BF·Lh at the hopper's front width BF (seed 8.2: 0.95 m for
    /// CV013/CV014, against wo 0.89 m inside the liners: 12 % more load).
    pub overburden_width_m: Option<f64>,
}

/// Which overburden boundary is applied at the top of the modelled slice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Overburden {
    /// Servo lid at the Roberts / AS 3774 vertical pressure (corrected surcharge).
    Roberts,
    /// Same with the seed's literal surcharge formula (hs added as metres).
    RobertsSeedLiteral,
    /// No lid: the slice's own weight only.
    None,
    /// Same servo, but the outlet target is the outlet load measured at rest in the coarse
    /// full-hopper DEM (the feeder DEM's coarse full-hopper model) instead of Roberts' Vf (the lid keeps the
    /// Roberts pressure shape, scaled to the DEM's pvod).
    FullHopper,
}

/// The force a calibration matches to the site's 90.89 kN.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Matched {
    /// The steady plateau: the shear's mean over the window (`shear_kn`).
    #[default]
    Plateau,
    /// The shear-force peak during the start-up ramp (`peak_kn`; seed 9.4 measured the
    /// start-up condition).
    Peak,
    /// The plateau at the outlet servo's target load: shear × target / load, with the load
    /// through the outlet plane averaged over the same window. The belt shear is the load
    /// through the outlet times the shear zone's equivalent friction μE (Roberts' Ff = μE·Vf,
    /// seed 8.4.2), and the servo holds the load only to a few per cent (3–7 % under its
    /// target in the target-load calibration's window), so this is μE × the load the
    /// scenario states: the friction is not fitted to make up the servo's error.
    TargetLoad,
}

impl Matched {
    /// (force, SE) \[kN\] from a run's plateau ± SE, its start-up peak and its (outlet load,
    /// target) \[kN\]; None when `self` needs what is missing, not finite or not positive.
    /// The SE of [`Matched::TargetLoad`] is the plateau's scaled by the same ratio (the window
    /// mean of the load is far steadier than the shear: its own scatter is left out).
    pub fn force(
        self,
        shear_kn: f64,
        se_kn: f64,
        peak_kn: Option<f64>,
        load: Option<(f64, f64)>,
    ) -> Option<(f64, f64)> {
        match self {
            Matched::Plateau => Some((shear_kn, se_kn)),
            Matched::Peak => peak_kn.filter(|p| p.is_finite()).map(|p| (p, se_kn)),
            Matched::TargetLoad => {
                let (l, t) =
                    load.filter(|(l, t)| l.is_finite() && t.is_finite() && *l > 0.0 && *t > 0.0)?;
                Some((shear_kn * t / l, se_kn * t / l))
            }
        }
    }

    /// What is matched, for the report and the calibration file's note.
    pub fn text(self) -> &'static str {
        match self {
            Matched::Plateau => "the steady shear-force plateau after the ramp",
            Matched::Peak => {
                "the shear-force peak during the start-up ramp (seed 9.4: the site figure is the start-up condition)"
            }
            Matched::TargetLoad => {
                "the steady plateau at the outlet servo's target load: shear × target / load through the outlet (μE × the scenario's load; the servo's own error is not fitted)"
            }
        }
    }

    /// The short name ([`Calibration::target`]).
    pub fn short(self) -> &'static str {
        match self {
            Matched::Plateau => "steady plateau",
            Matched::Peak => "start-up peak",
            Matched::TargetLoad => "steady plateau at the target load",
        }
    }
}

impl std::str::FromStr for Matched {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "plateau" => Ok(Matched::Plateau),
            "peak" => Ok(Matched::Peak),
            "target-load" => Ok(Matched::TargetLoad),
            _ => Err(format!(
                "unknown matched quantity {s:?} (plateau | peak | target-load)"
            )),
        }
    }
}

/// The `[dem]` names of the four friction coefficients, in the order of
/// the calibration's friction path (`feeder_dem::calibrate::FrictionPath::held`).
pub const FRICTION_KEYS: [&str; 4] = [
    "mu_s_coal_coal",
    "mu_s_coal_steel",
    "mu_s_coal_rubber",
    "mu_r",
];

/// Which of [`FRICTION_KEYS`] `names` (`[dem] calibration_held`) holds; an unknown or
/// repeated name, or all four, is an error saying which.
pub fn held_flags(names: &[String]) -> Result<[bool; 4], String> {
    let mut h = [false; 4];
    for name in names {
        let k = FRICTION_KEYS
            .iter()
            .position(|k| k == name)
            .ok_or_else(|| {
                format!(
                    "unknown coefficient \"{name}\" (one of {})",
                    FRICTION_KEYS.join(", ")
                )
            })?;
        if h[k] {
            return Err(format!("\"{name}\" named twice"));
        }
        h[k] = true;
    }
    if h.iter().all(|&x| x) {
        return Err("all four held leaves nothing to fit to the shear".into());
    }
    Ok(h)
}

/// Errors in the `[dem]` table: (key, value, reason).
#[derive(Debug, Clone)]
pub struct DemKeyError {
    /// Key path, e.g. `dem.fine_radius_m`.
    pub key: String,
    /// Value as text.
    pub value: String,
    /// What is required.
    pub reason: String,
}

impl DemTable {
    /// `calibration_match` as the quantity it names (None when absent); an unknown name is
    /// the error naming the key.
    pub fn calibration_match(&self) -> Result<Option<Matched>, DemKeyError> {
        self.calibration_match
            .as_deref()
            .map(|m| {
                m.parse().map_err(|reason| DemKeyError {
                    key: "dem.calibration_match".into(),
                    value: format!("{m:?}"),
                    reason,
                })
            })
            .transpose()
    }

    /// Range checks of the keys that are present (called by the scenario validation).
    pub fn check(&self) -> Result<(), DemKeyError> {
        let pos = [
            ("hopper_length_m", self.hopper_length_m),
            ("belt_length_m", self.belt_length_m),
            ("belt_width_m", self.belt_width_m),
            ("unmodified_side_height_m", self.unmodified_side_height_m),
            ("downstream_skirt_height_m", self.downstream_skirt_height_m),
            ("discharge_distance_m", self.discharge_distance_m),
            ("slice_height_m", self.slice_height_m),
            ("fine_radius_m", self.fine_radius_m),
            ("coarse_radius_m", self.coarse_radius_m),
            ("time_step_fraction", self.time_step_fraction),
            ("coal_shear_modulus_pa", self.coal_shear_modulus_pa),
            ("fill_time_s", self.fill_time_s),
            ("ramp_time_s", self.ramp_time_s),
            ("sample_interval_s", self.sample_interval_s),
            ("particle_density_kg_m3", self.particle_density_kg_m3),
            ("overburden_width_m", self.overburden_width_m),
        ];
        for (k, v) in pos {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return Err(err(k, v, "must be > 0"));
            }
        }
        let nonneg = [
            ("tail_clearance_m", self.tail_clearance_m),
            ("modification_length_m", self.modification_length_m),
            ("fine_layer_m", self.fine_layer_m),
            ("radius_spread", self.radius_spread),
            ("overburden_factor", self.overburden_factor),
            ("steady_time_s", self.steady_time_s),
            ("mu_s_coal_coal", self.mu_s_coal_coal),
            ("mu_s_coal_steel", self.mu_s_coal_steel),
            ("mu_s_coal_rubber", self.mu_s_coal_rubber),
            ("mu_r", self.mu_r),
            ("vtk_interval_s", self.vtk_interval_s),
            (
                "cohesion_energy_density_j_m3",
                self.cohesion_energy_density_j_m3,
            ),
        ];
        for (k, v) in nonneg {
            if let Some(v) = v
                && !(v.is_finite() && v >= 0.0)
            {
                return Err(err(k, v, "must be ≥ 0"));
            }
        }
        if let Some(a) = self.half_angle_deg
            && !(a > 0.0 && a < 60.0)
        {
            return Err(err("half_angle_deg", a, "must be in (0°, 60°)"));
        }
        if let Some(s) = self.radius_spread
            && s >= 0.5
        {
            return Err(err("radius_spread", s, "must be < 0.5"));
        }
        if let Some(f) = self.time_step_fraction
            && f > 0.5
        {
            return Err(err(
                "time_step_fraction",
                f,
                "must be ≤ 0.5 of the Rayleigh time (10–20 % advised, seed 10.2.3)",
            ));
        }
        if let (Some(f), Some(c)) = (self.fine_radius_m, self.coarse_radius_m)
            && c < f
        {
            return Err(err(
                "coarse_radius_m",
                c,
                "must be ≥ dem.fine_radius_m (coarse particles go on top, seed 10.4)",
            ));
        }
        if let Some(o) = &self.overburden
            && parse_overburden(o).is_none()
        {
            return Err(DemKeyError {
                key: "dem.overburden".into(),
                value: format!("{o:?}"),
                reason:
                    "must be \"roberts\", \"roberts-seed-literal\", \"full-hopper\" or \"none\""
                        .into(),
            });
        }
        if let Some(h) = &self.calibration_held
            && let Err(reason) = held_flags(h)
        {
            return Err(DemKeyError {
                key: "dem.calibration_held".into(),
                value: format!("{h:?}"),
                reason,
            });
        }
        self.calibration_match()?;
        if let Some(o) = &self.overburden_at
            && !matches!(o.as_str(), "lid" | "outlet")
        {
            return Err(DemKeyError {
                key: "dem.overburden_at".into(),
                value: format!("{o:?}"),
                reason: "must be \"lid\" or \"outlet\"".into(),
            });
        }
        if let Some(o) = &self.fine_particles
            && !FINE_PARTICLE_KEYS.contains(&o.as_str())
        {
            return Err(DemKeyError {
                key: "dem.fine_particles".into(),
                value: format!("{o:?}"),
                reason: format!(
                    "must be one of {}",
                    FINE_PARTICLE_KEYS.map(|k| format!("{k:?}")).join(", ")
                ),
            });
        }
        if let Some(f) = &self.fidelity
            && !matches!(f.as_str(), "standard" | "high")
        {
            return Err(DemKeyError {
                key: "dem.fidelity".into(),
                value: format!("{f:?}"),
                reason: "must be \"standard\" or \"high\"".into(),
            });
        }
        Ok(())
    }
}

fn err(k: &str, v: f64, r: &str) -> DemKeyError {
    DemKeyError {
        key: format!("dem.{k}"),
        value: v.to_string(),
        reason: r.into(),
    }
}

/// Parses the `overburden` key.
pub fn parse_overburden(s: &str) -> Option<Overburden> {
    match s {
        "roberts" => Some(Overburden::Roberts),
        "roberts-seed-literal" => Some(Overburden::RobertsSeedLiteral),
        "none" => Some(Overburden::None),
        "full-hopper" => Some(Overburden::FullHopper),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cohesion_must_be_finite_and_not_negative() {
        for bad in [-1.0, f64::NAN, f64::INFINITY] {
            let t = DemTable {
                cohesion_energy_density_j_m3: Some(bad),
                ..Default::default()
            };
            let e = t.check().unwrap_err();
            assert_eq!(e.key, "dem.cohesion_energy_density_j_m3", "{bad}");
        }
        for ok in [0.0, 1e6] {
            let t = DemTable {
                cohesion_energy_density_j_m3: Some(ok),
                ..Default::default()
            };
            assert!(t.check().is_ok(), "{ok}");
        }
    }

    #[test]
    fn particle_density_must_be_finite_and_positive() {
        for bad in [0.0, -1357.0, f64::NAN, f64::INFINITY] {
            let t = DemTable {
                particle_density_kg_m3: Some(bad),
                ..Default::default()
            };
            let e = t.check().unwrap_err();
            assert_eq!(e.key, "dem.particle_density_kg_m3", "{bad}");
        }
        let ok = DemTable {
            particle_density_kg_m3: Some(1879.0),
            ..Default::default()
        };
        assert!(ok.check().is_ok());
        assert!(DemTable::default().check().is_ok());
    }
}
