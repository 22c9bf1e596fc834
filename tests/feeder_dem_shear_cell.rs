//! Jenike shear cell of the DEM particles (crates/feeder-dem/src/lab/shear_cell/): physics checks
//! with tolerances from the contact law and the literature, never from the code's output.

use feeder_dem::DemSettings;
use feeder_dem::config::Friction;
use feeder_dem::lab::shear_cell::{self, CellKind, ShearCellOptions};
use feeder_dem::lab::{LabMaterial, figure_table};
use feeder_model::scenario::Scenario;

/// The feeder's fine spheres (R 0.05 m, 10 % spread, time step 15 % of the Rayleigh time)
/// at G 1e7 Pa — softer than the feeder's 1e8 so the tests run at a 3.2 × longer step;
/// the overlaps stay below 3 % of R at 10 kPa, where the friction angle of a sphere bed
/// does not depend on the stiffness.
fn spheres(friction: Friction) -> LabMaterial {
    LabMaterial {
        radius_m: 0.05,
        radius_spread: 0.1,
        shape: feeder_dem::FineShape::Spheres,
        coal_shear_modulus_pa: 1e7,
        time_step_fraction: 0.15,
        friction,
        threads: 2,
        seed: 7,
        particle_density_kg_m3: None,
        cohesion_energy_density_j_m3: 0.0,
    }
}

fn friction(mu_cc: f64, mu_cs: f64, mu_r: f64) -> Friction {
    Friction {
        mu_s_coal_coal: mu_cc,
        mu_s_coal_steel: mu_cs,
        mu_s_coal_rubber: 0.6,
        mu_r,
    }
}

/// A small cell for the tests: annulus 0.4–1.0 m (6 diameters across), one level of
/// 10 kPa, 3 s of shear (0.3 m at the mean radius, steady after ≈ 0.2 m), window the last
/// half.
fn small() -> ShearCellOptions {
    ShearCellOptions {
        normal_stresses_pa: vec![10e3],
        inner_radius_m: 0.4,
        outer_radius_m: 1.0,
        consolidation_time_s: 0.6,
        first_stage_time_s: 3.0,
        progress: false,
        ..ShearCellOptions::default()
    }
}

/// Wall test on the rotating plate. Exact bounds from the contact law: every plate contact
/// carries |Ft| ≤ μ·Fn (Coulomb), so the measured τw/σw cannot exceed the particle–plate μ
/// (3 % allowed for the uniform-σ conversion of the torque, r from 0.4 to 1.0 m, and the
/// window mean), and a frictionless plate (μ = 0) transmits no torque at all (flat plate:
/// only vertical normal forces; |τw/σw| < 0.01). A bed that cannot roll (μr = 1 ≥ μs) and is
/// stronger inside (coal–coal μs 0.6) than on the plate (μ 0.3) slides on it — the
/// spheres next to the plate move at less than half its speed — and mobilises a large part
/// of μ: more than 40 %. (It does not reach μ: the bottom spheres stick and slip, a 3-sphere
/// clump bed behaves the same, ≈ 0.17–0.19 at μ 0.3, while one caged sphere on the same
/// plate gives 0.300; the DEM's bulk wall friction is a property of the bed, not just μ.)
#[test]
fn wall_test_obeys_the_coulomb_bound_on_the_plate() {
    let opts = ShearCellOptions {
        internal: false,
        ..small()
    };
    for mu in [0.0, 0.3] {
        let m = spheres(friction(0.6, mu, 1.0));
        let t = shear_cell::run_test(&m, &opts, CellKind::Wall, None, 0.0).unwrap();
        let s = &t.stages[0];
        println!(
            "wall μ {mu}: {} spheres, τ/σ {:.4} ± {:.4}, σ {:.0} lid {:.0}, roll {:.3}, u(z) {:?}",
            t.spheres,
            s.ratio,
            s.ratio_se,
            s.sigma_pa,
            s.lid_pa,
            s.base_roll,
            &s.profile[..3]
        );
        if mu == 0.0 {
            assert!(
                s.ratio.abs() < 0.01,
                "frictionless plate: τw/σw = {:.4}",
                s.ratio
            );
        } else {
            assert!(
                s.ratio <= 1.03 * mu && s.ratio > 0.4 * mu,
                "τw/σw = {:.4}, plate μ = {mu}",
                s.ratio
            );
            // the bed slides: the particles next to the plate move much slower than it
            assert!(
                s.profile[0].1 < 0.5,
                "u next to the plate {:?}",
                s.profile[0]
            );
        }
    }
}

/// Coal on coal: frictionless spheres (μs = μr = 0) still resist shear by geometric
/// interlocking, τ/σ ≈ 0.1 at steady state (≈ 5–7°, Peyneau & Roux 2008), far below spheres
/// with μs 0.5 and a little rolling resistance (≈ 20–30° in the literature, e.g. 0.38–0.5
/// for μ 0.5 spheres). Bounds: frictionless 2–10°, frictional 17–35° and at least 10° above
/// the frictionless bed. The same runs check the stress measurement: the mean lid stress is
/// the servo's target within 3 %; with gravity off and frictionless side walls the base
/// carries the lid force (within 2 %) and the opposite torque (within 5 %).
#[test]
fn internal_friction_frictionless_and_frictional_spheres() {
    let opts = ShearCellOptions {
        wall: false,
        ..small()
    };
    let mut angles = vec![];
    for (mu, mu_r) in [(0.0, 0.0), (0.5, 0.1)] {
        let m = spheres(friction(mu, 0.3, mu_r));
        let t = shear_cell::run_test(&m, &opts, CellKind::Internal, None, 0.0).unwrap();
        let s = &t.stages[0];
        println!(
            "μ {mu} μr {mu_r}: {} spheres, τ/σ {:.4} ± {:.4} ({:.2}°), lid {:.0} Pa, base/lid {:.4}, \
             torque {:.4}, band z {:.2}, ρ {:.0}, wall {:.1} s",
            t.spheres,
            s.ratio,
            s.ratio_se,
            s.angle_deg,
            s.lid_pa,
            s.weight_balance,
            s.torque_balance,
            s.band_z_m,
            s.band_density_kg_m3,
            t.wall_s
        );
        assert!(
            (s.lid_pa / 10e3 - 1.0).abs() < 0.03,
            "lid stress {:.0} Pa vs the target 10 kPa",
            s.lid_pa
        );
        assert!(
            (s.weight_balance - 1.0).abs() < 0.02,
            "base/lid {}",
            s.weight_balance
        );
        assert!(
            (s.torque_balance - 1.0).abs() < 0.05,
            "−T_base/T_lid {}",
            s.torque_balance
        );
        // the sheared material is denser than nothing and looser than a random close packing
        let rho_p = 1357.0;
        assert!(
            s.band_density_kg_m3 > 0.45 * rho_p && s.band_density_kg_m3 < 0.66 * rho_p,
            "shear-zone density {}",
            s.band_density_kg_m3
        );
        angles.push(s.angle_deg);
    }
    assert!(
        angles[0] > 2.0 && angles[0] < 10.0,
        "frictionless spheres: {:.2}°",
        angles[0]
    );
    assert!(
        angles[1] > 17.0 && angles[1] < 35.0 && angles[1] > angles[0] + 10.0,
        "μ 0.5 spheres: {:.2}° (frictionless {:.2}°)",
        angles[1],
        angles[0]
    );
}

/// Dense preparation of a clump bed. Tetrahedral 4-sphere clumps filled on a lattice of their
/// bounding diameter hold ≈ 22 % solids; at full friction (μs 0.5, μr 0.1) they lock into a
/// skeleton that the lid's 10 kPa barely compacts. Settled frictionless first
/// (`dense_prep_time_s`), they pack as a random packing of grains and, sheared at full friction,
/// the shear zone lies where sheared granular beds do: between 45 % solids and the ≈ 70 % of
/// the densest random packings of such clumps, denser than the unprepared bed by more than
/// the ± 2 % scatter of a steady window. The stresses still balance (lid at its target).
#[test]
fn dense_preparation_packs_a_clump_bed_before_the_shear() {
    let m = LabMaterial {
        shape: feeder_dem::FineShape::TetraClumps,
        ..spheres(friction(0.5, 0.3, 0.1))
    };
    // 4 clump diameters (0.175 m) across the annulus, 3 between the vanes
    let sized = ShearCellOptions::sized_for(&m);
    let loose_opts = ShearCellOptions {
        wall: false,
        outer_radius_m: 1.2,
        bed_height_m: sized.bed_height_m,
        wall_bed_height_m: sized.wall_bed_height_m,
        ..small()
    };
    let dense_opts = ShearCellOptions {
        dense_prep_time_s: 2.0,
        ..loose_opts.clone()
    };
    let rho_p = 1357.0;
    let mut rho = vec![];
    for o in [&loose_opts, &dense_opts] {
        let t = shear_cell::run_test(&m, o, CellKind::Internal, None, 0.0).unwrap();
        let s = &t.stages[0];
        println!(
            "prep {} s: {} spheres, band ρ {:.0} (bed {:.0}) kg/m³, τ/σ {:.3}, lid {:.0} Pa, wall {:.1} s",
            o.dense_prep_time_s,
            t.spheres,
            s.band_density_kg_m3,
            s.bed_density_kg_m3,
            s.ratio,
            s.lid_pa,
            t.wall_s
        );
        assert!(
            (s.lid_pa / 10e3 - 1.0).abs() < 0.03,
            "lid stress {:.0} Pa vs the target 10 kPa",
            s.lid_pa
        );
        rho.push(s.band_density_kg_m3 / rho_p);
    }
    assert!(
        rho[1] > 0.45 && rho[1] < 0.70,
        "prepared clump bed: shear zone at {:.3} solids",
        rho[1]
    );
    assert!(
        rho[1] > 1.02 * rho[0],
        "prepared {:.3} vs unprepared {:.3} solids",
        rho[1],
        rho[0]
    );
}

/// Bad options are errors naming the field (no simulation is started).
#[test]
fn bad_options_name_the_field() {
    let m = spheres(friction(0.5, 0.4, 0.1));
    let cases: Vec<(ShearCellOptions, &str)> = vec![
        (
            ShearCellOptions {
                normal_stresses_pa: vec![],
                ..small()
            },
            "normal_stresses_pa",
        ),
        (
            ShearCellOptions {
                normal_stresses_pa: vec![5e3, -1.0],
                ..small()
            },
            "normal_stresses_pa[1]",
        ),
        (
            ShearCellOptions {
                outer_radius_m: 0.6,
                ..small()
            },
            "outer_radius_m",
        ),
        (
            ShearCellOptions {
                shear_speed_m_s: f64::NAN,
                ..small()
            },
            "shear_speed_m_s",
        ),
        (
            ShearCellOptions {
                steady_fraction: 1.5,
                ..small()
            },
            "steady_fraction",
        ),
        (
            ShearCellOptions {
                bed_height_m: 0.2,
                ..small()
            },
            "bed_height_m",
        ),
        (
            ShearCellOptions {
                dense_prep_time_s: -1.0,
                ..small()
            },
            "dense_prep_time_s",
        ),
        (
            ShearCellOptions {
                vane_count: 1,
                ..small()
            },
            "vane_count",
        ),
        (
            ShearCellOptions {
                internal: false,
                wall: false,
                ..small()
            },
            "internal and wall",
        ),
    ];
    for (o, field) in cases {
        let e = shear_cell::figures(&m, &o).unwrap_err().to_string();
        assert!(e.contains(field), "{field}: {e}");
    }
    let bad_material = LabMaterial {
        radius_m: -0.05,
        ..m
    };
    let e = shear_cell::figures(&bad_material, &small())
        .unwrap_err()
        .to_string();
    assert!(e.contains("material.radius_m"), "{e}");
}

fn cv014() -> LabMaterial {
    let s = Scenario::load(std::path::Path::new("models/cv014.toml")).unwrap();
    LabMaterial::from_settings(&DemSettings::from_scenario(&s).unwrap())
}

/// Prints the report of both tests at the default options (the measured figures of
/// docs/lab.md). Slow: run with `--ignored --nocapture`.
#[test]
#[ignore = "slow (≈ 3 min per friction): the measured δ / φw tables"]
fn measure_calibrated_and_base_friction() {
    let m = cv014();
    let base = Friction {
        mu_s_coal_coal: 0.55,
        mu_s_coal_steel: 0.45,
        mu_s_coal_rubber: 0.6,
        mu_r: 0.15,
    };
    let which = std::env::var("SHEAR_CELL_WHICH").unwrap_or_else(|_| "both".into());
    for (name, mat) in [("calibrated", m), ("base", m.with_friction(base))] {
        if which != "both" && which != name {
            continue;
        }
        let t0 = std::time::Instant::now();
        let r = shear_cell::run(&mat, &ShearCellOptions::default()).unwrap();
        println!(
            "== {name} friction {:?}, G {:.0e} Pa: wall {:.0} s",
            mat.friction,
            mat.coal_shear_modulus_pa,
            t0.elapsed().as_secs_f64()
        );
        for t in [&r.internal, &r.wall].into_iter().flatten() {
            println!(
                "{:?}: {} spheres, dt {:.2e} s, {:.1} s simulated, wall {:.0} s",
                t.kind, t.spheres, t.time_step_s, t.simulated_s, t.wall_s
            );
            for s in &t.stages {
                println!(
                    "  σ★ {:.0}: lid {:.0} σ {:.0} τ {:.0} τ/σ {:.3}±{:.3} drift {:+.3} angle {:.1} band z {:.2} th {:.2} ρ {:.0}/{:.0} I {:.4} wb {:.3} tb {:.3} lid z {:.3}",
                    s.target_pa,
                    s.lid_pa,
                    s.sigma_pa,
                    s.tau_pa,
                    s.ratio,
                    s.ratio_se,
                    s.ratio_drift,
                    s.angle_deg,
                    s.band_z_m,
                    s.band_thickness_m,
                    s.band_density_kg_m3,
                    s.bed_density_kg_m3,
                    s.inertial_number,
                    s.weight_balance,
                    s.torque_balance,
                    s.lid_z_m
                );
                let p: Vec<String> = s
                    .profile
                    .iter()
                    .map(|(z, u)| format!("{z:.3}:{u:.2}"))
                    .collect();
                println!("    u(z) {}", p.join(" "));
                let h: Vec<String> = s
                    .history
                    .iter()
                    .map(|(t, r)| format!("{t:.2}:{r:.3}"))
                    .collect();
                println!("    τ/σ(t) {}", h.join(" "));
            }
        }
        print!("{}", figure_table(&r.figures()));
    }
}
