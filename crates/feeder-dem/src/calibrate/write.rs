//! Writing the calibration file and the load surrogate's source note; UTC dates; the
//! particle model in words; the DEM of a prediction at the calibrated friction.

use super::*;

/// Header of the calibration file.
pub(super) const FILE_HEADER: &str = "# DEM friction calibrated to the site shear force (written by `feeder calibrate`).\n\
# μ = s* × base: s* where the weighted response line over the pooled runs crosses 90.89 kN.\n\
# [[run]]: every run (old and new). scale = s; shear_kn ± shear_se_kn = plateau mean ± SE; peak_kn = start-up peak;\n\
# outlet_load_kn / outlet_target_kn = the window's mean load through the outlet / the servo's target (--match target-load);\n\
# fill_seed = the fill's identity (same seed + same fingerprint = the same fill); fingerprint = the model settings\n\
# ([fingerprints.<hash>] lists them); made_by = the invocation that made the run; pooled = in the fit above.\n";

/// Writes the calibration file: the fitted friction, the note, every run in `records` and
/// the settings of every fingerprint they name (from `fingerprints`).
pub fn write_calibration(
    path: &std::path::Path,
    c: &Calibration,
    scenario_note: &str,
    records: &[RunRecord],
    fingerprints: &BTreeMap<String, BTreeMap<String, String>>,
) -> Result<(), FeederDemError> {
    let pooled = records.iter().filter(|r| r.pooled).count();
    let fitted = c.response.is_some() && c.scale_se.is_finite();
    let stored = as_stored(&c.friction);
    let f = CalibrationFile {
        mu_s_coal_coal: stored.mu_s_coal_coal,
        mu_s_coal_steel: stored.mu_s_coal_steel,
        mu_s_coal_rubber: stored.mu_s_coal_rubber,
        mu_r: stored.mu_r,
        scale: Some(round4(c.scale)),
        scale_se: fitted.then(|| round4(c.scale_se)),
        particle_density_kg_m3: c.particle_density_kg_m3,
        stream_density_target_kg_m3: c.stream_match.map(|m| m.target_kg_m3),
        note: format!(
            "feeder calibrate ({}): CV014 after alteration, {} matched to {TARGET_SHEAR_KN} kN ± 2 % (reference-data §4); {scenario_note}; \
             path {}; {} of the {} runs listed pooled \
             ({} new in this invocation); fitted s = {:.4}{}: {} {:.2} ± {:.2} kN ({}); search stopped: {}; each run: fresh fill \
             at its own friction ({:.0} s settle), {:.0} s ramp, {:.0} s steady, mean over the last {:.1} s ± SE of {} blocks; {}{}",
            today(),
            c.target,
            c.path.text(),
            pooled,
            records.len(),
            c.runs.len(),
            c.scale,
            if fitted {
                format!(" ± {:.4}", c.scale_se)
            } else {
                String::new()
            },
            if fitted {
                "response line at s*"
            } else {
                "the run nearest the target"
            },
            c.shear_kn,
            c.shear_se_kn,
            if c.within_tolerance {
                "within ± 2 %"
            } else {
                "NOT within ± 2 %"
            },
            c.stop,
            c.times.fill_s,
            c.times.ramp_s,
            c.times.steady_s,
            c.times.window_s,
            c.times.blocks,
            response_text(c.response.as_ref()),
            match (c.particle_density_kg_m3, c.stream_match) {
                (Some(rho), Some(m)) => format!(
                    "; --match-stream-density: each run at its own ρp = {:.0} / φ̂(s), so that its stream past the gate has the site's bulk density (seed 9.1/9.4); {}; ρp is applied with the friction wherever this file is read",
                    m.target_kg_m3,
                    stream_match_text(rho, &m)
                ),
                _ => String::new(),
            },
        ),
        runs: vec![],
        run: records.to_vec(),
        fingerprints: fingerprints
            .iter()
            .filter(|(h, _)| records.iter().any(|r| r.fingerprint.as_ref() == Some(*h)))
            .map(|(h, m)| (h.clone(), m.clone()))
            .collect(),
    };
    let text = format!(
        "{FILE_HEADER}{}",
        toml::to_string(&f).map_err(|e| io_err(path, e))?
    );
    feeder_model::atomic::write(path, text).map_err(|e| io_err(path, e))
}

/// The current UTC time as `YYYY-MM-DD HH:MM:SS`.
pub fn now_utc() -> String {
    jiff::Timestamp::now()
        .strftime("%Y-%m-%d %H:%M:%S")
        .to_string()
}

/// Today's UTC date (YYYY-MM-DD).
pub fn today() -> String {
    jiff::Timestamp::now().strftime("%Y-%m-%d").to_string()
}

/// UTC date (YYYY-MM-DD) of a Unix time \[s\]; `None` outside jiff's range (years
/// −9999 to 9999).
pub fn date_of_unix(secs: i64) -> Option<String> {
    jiff::Timestamp::from_second(secs)
        .ok()
        .map(|t| t.strftime("%Y-%m-%d").to_string())
}

pub(super) fn round4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

/// The friction as the calibration file stores it (4 decimals): what every scenario that reads
/// the file runs, so the capacity predictions and the load curve are made at it too.
pub(super) fn as_stored(fr: &Friction) -> Friction {
    Friction {
        mu_s_coal_coal: round4(fr.mu_s_coal_coal),
        mu_s_coal_steel: round4(fr.mu_s_coal_steel),
        mu_s_coal_rubber: round4(fr.mu_s_coal_rubber),
        mu_r: round4(fr.mu_r),
    }
}

/// `x` rounded to 0.01 (kN in the run records).
pub(super) fn round2(x: f64) -> f64 {
    (x * 100.0).round() / 100.0
}

pub(super) fn round1(x: f64) -> f64 {
    (x * 10.0).round() / 10.0
}

/// The particles of a run in words, for the calibration file and the load curve: the fine
/// layer (spheres or 3-sphere clumps, its radius and depth, or "through the slice"), the
/// coarse particles above it and whether the slice is resupplied.
pub fn particle_model_text(st: &DemSettings) -> String {
    let shape = st.fine_shape.text();
    let mut t = if st.fine_layer_m >= st.slice_height_m {
        format!(
            "fine {shape} R {} m through the {} m slice",
            st.fine_radius_m, st.slice_height_m
        )
    } else {
        format!(
            "fine {shape} R {} m up to {} m above the outlet, spheres R {} m above (slice {} m)",
            st.fine_radius_m, st.fine_layer_m, st.coarse_radius_m, st.slice_height_m
        )
    };
    t.push_str(&format!(
        " (fine radii {:.3}–{:.3} m)",
        st.fine_radius_m * (1.0 - st.radius_spread),
        st.fine_radius_m
    ));
    if st.fill_top_up {
        t.push_str(", topped up in the fill");
    }
    if st.resupply {
        t.push_str(", resupplied from above");
    }
    if st.cohesion_energy_density_j_m3 > 0.0 {
        t.push_str(&format!(
            ", coal–coal cohesion k {:.3e} J/m³",
            st.cohesion_energy_density_j_m3
        ));
    }
    t
}

/// The source line of the DEM load surrogate: run file, date, settings, friction, result.
pub(super) fn surrogate_source(
    st: &DemSettings,
    fr: &Friction,
    csv: &Path,
    steady_kn: f64,
) -> String {
    format!(
        "the CV014 start-up run {} of `feeder calibrate` on {} (fill {:.0} s, ramp 0 → {} m/s over {:.0} s, steady {:.0} s; {}, overburden at the {}) at μs coal-coal {:.3}, coal-steel {:.3}, coal-rubber {:.3}, μr {:.3}; steady shear there {:.2} kN vs site {TARGET_SHEAR_KN} kN ({:+.1} %)",
        csv.display(),
        today(),
        st.fill_time_s,
        st.belt_speed_m_s,
        st.ramp_time_s,
        st.steady_time_s,
        particle_model_text(st),
        if st.overburden_at_outlet {
            "outlet"
        } else {
            "lid"
        },
        fr.mu_s_coal_coal,
        fr.mu_s_coal_steel,
        fr.mu_s_coal_rubber,
        fr.mu_r,
        steady_kn,
        100.0 * (steady_kn - TARGET_SHEAR_KN) / TARGET_SHEAR_KN
    )
}

/// Declares the particle model's `[dem]` keys once: the list [`PARTICLE_MODEL_KEYS`] and
/// [`carry_particle_model`], which copies them from one table to another.
macro_rules! particle_model_keys {
    ($($k:ident),* $(,)?) => {
        /// The `[dem]` keys of the particle model carried from the calibrated scenario to
        /// every feeder of the blind predictions ([`prediction_dem`]): the particles and their
        /// boundary model (sizes, layers, shape, stiffness, time step, overburden, slice,
        /// resupply, density), not a feeder's geometry.
        pub const PARTICLE_MODEL_KEYS: &[&str] = &[$(stringify!($k)),*];

        /// Sets every [`PARTICLE_MODEL_KEYS`] key of `to` to its value in `from`; returns
        /// `key old → new` for each key that changed.
        fn carry_particle_model(to: &mut DemTable, from: &DemTable) -> Vec<String> {
            fn show<T: std::fmt::Debug>(v: &Option<T>) -> String {
                v.as_ref().map_or("(default)".into(), |x| format!("{x:?}"))
            }
            let mut diff = vec![];
            $(
                if to.$k != from.$k {
                    diff.push(format!("{} {} → {}", stringify!($k), show(&to.$k), show(&from.$k)));
                    to.$k = from.$k.clone();
                }
            )*
            diff
        }
    };
}

particle_model_keys!(
    fidelity,
    slice_height_m,
    fine_layer_m,
    fine_radius_m,
    coarse_radius_m,
    radius_spread,
    overburden,
    overburden_factor,
    overburden_at,
    fine_particles,
    time_step_fraction,
    coal_shear_modulus_pa,
    resupply,
    particle_density_kg_m3,
    cohesion_energy_density_j_m3,
    fill_top_up,
);

/// The `[dem]` table of a feeder's blind capacity prediction: the feeder's own table `own`
/// with the calibrated scenario's particle model ([`PARTICLE_MODEL_KEYS`] of `calibrated`,
/// a key it leaves out left out too, i.e. the default), the calibrated ρp `rho` when the
/// calibration fitted one (`--match-stream-density`; else the calibrated scenario's own),
/// the calibrated friction and no calibration file. Also returns `key own → carried` for
/// every carried key whose value differs from the feeder's own.
pub fn prediction_dem(
    calibrated: &DemTable,
    friction: &Friction,
    rho: Option<f64>,
    own: &DemTable,
) -> (DemTable, Vec<String>) {
    let mut d = own.clone();
    let mut from = calibrated.clone();
    if rho.is_some() {
        from.particle_density_kg_m3 = rho;
    }
    let diff = carry_particle_model(&mut d, &from);
    d.mu_s_coal_coal = Some(friction.mu_s_coal_coal);
    d.mu_s_coal_steel = Some(friction.mu_s_coal_steel);
    d.mu_s_coal_rubber = Some(friction.mu_s_coal_rubber);
    d.mu_r = Some(friction.mu_r);
    d.calibration_file = Some(String::new());
    (d, diff)
}
