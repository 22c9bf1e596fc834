//! The DEM laboratory tests of `feeder lab` (crates/feeder-dem/src/lab/) against physics, not
//! against their own output: random packings of spheres, the flat heap of frictionless
//! spheres, and Coulomb sliding of a bed that cannot roll.
//!
//! The particles are the feeder's fine spheres (R 0.05 m, radii in [0.045, 0.05] m) with a
//! softer coal (G 1e7 instead of the scenario's 1e8: Δt 3.2 × longer; the overlaps under
//! the ≤ 1 m beds stay below 1 % of R, so the packing and friction physics are the same).

use feeder_dem::Friction;
use feeder_dem::lab::cli::{LabTest, parse_tests, resolve_material};
use feeder_dem::lab::density::{self, DensityOptions};
use feeder_dem::lab::repose::{self, ReposeOptions};
use feeder_dem::lab::tilt::{self, TiltOptions};
use feeder_dem::lab::{LabMaterial, line_fit};

fn material(cc: f64, cs: f64, cr: f64, mu_r: f64) -> LabMaterial {
    soft(cc, cs, cr, mu_r, 1e7)
}

fn soft(cc: f64, cs: f64, cr: f64, mu_r: f64, g_pa: f64) -> LabMaterial {
    LabMaterial {
        radius_m: 0.05,
        radius_spread: 0.1,
        shape: feeder_dem::FineShape::Spheres,
        coal_shear_modulus_pa: g_pa,
        time_step_fraction: 0.15,
        friction: Friction {
            mu_s_coal_coal: cc,
            mu_s_coal_steel: cs,
            mu_s_coal_rubber: cr,
            mu_r,
        },
        threads: 2,
        seed: 7,
        particle_density_kg_m3: None,
        cohesion_energy_density_j_m3: 0.0,
    }
}

/// Poured packings: nearly frictionless spheres (μ 0.01, no rolling friction) settle to a
/// random close packing, φ ≈ 0.64 (Scott & Kilgour 1969; Silbert 2010: φ → 0.64 as
/// μ → 0) or denser where the flat floor templates crystalline layers (nearly equal
/// frictionless spheres order under gravity; a face-centred cubic crystal is 0.7405, the
/// densest packing of spheres); frictional spheres with rolling resistance (μ 1, μr 0.3) stay looser, near
/// random loose packing (≈ 0.55 for μ → ∞, Onoda & Liniger 1990; rolling resistance lowers
/// it further, ≈ 0.5). Bounds: 0.62–0.7405 for the first (random close packing less a
/// poured bed's looseness, up to the crystal), 0.45–0.59 and ≥ 0.04 below the first for
/// the second. The coal is at the scenario's G 1e8 here: at 1e7 the overlaps under the
/// 1.4 m bed would add ≈ 1 % to the nominal solid volume.
#[test]
fn poured_density_spans_random_close_to_loose_packing() {
    let o = DensityOptions::default();
    let smooth = density::run(&soft(0.01, 0.01, 0.01, 0.0, 1e8), &o).unwrap();
    let rough = density::run(&soft(1.0, 1.0, 1.0, 0.3, 1e8), &o).unwrap();
    let (a, b) = (smooth.core_solid_fraction, rough.core_solid_fraction);
    eprintln!(
        "core φ: frictionless {a:.4}, frictional {b:.4}; container {:.4} / {:.4}",
        smooth.solid_fraction, rough.solid_fraction
    );
    assert!((0.62..=0.7405).contains(&a), "frictionless core φ {a}");
    assert!((0.45..=0.59).contains(&b), "frictional core φ {b}");
    assert!(a - b >= 0.04, "frictional packing not looser: {a} vs {b}");
    // the struck-off container includes the looser wall layer: below the core, above 0.8 ×
    for r in [&smooth, &rough] {
        assert!(
            r.solid_fraction < r.core_solid_fraction + 0.01
                && r.solid_fraction > 0.8 * r.core_solid_fraction,
            "{} vs core {}",
            r.solid_fraction,
            r.core_solid_fraction
        );
        // the container was full: the bed stands above the rim
        assert!(r.bed_top_m > r.container_m + 0.1, "bed top {}", r.bed_top_m);
        // bulk density = solid fraction × the coal's 1357 kg/m³ (reference-data §6 Table 12)
        assert!((r.bulk_density_kg_m3 / r.solid_fraction - 1357.0).abs() < 1e-6);
    }
}

/// Heaps: spheres without friction cannot hold a slope (they spread to a layer one or two
/// spheres deep, φr < 10°); spheres with μ 0.8 and rolling friction 0.3 form a heap of
/// 22–50° (rolling resistance lets spheres hold coal-like angles, Zhou et al. 2002:
/// 25–40° for μ 0.4–0.8 with rolling friction).
#[test]
fn frictionless_heap_is_flat_and_frictional_heap_is_steep() {
    let o = ReposeOptions {
        cylinder_diameters: 8.0,
        fill_diameters: 20.0,
        max_heap_settle_s: 2.0,
        ..Default::default()
    };
    let flat = repose::run(&material(0.01, 0.01, 0.01, 0.0), &o).unwrap();
    assert!(
        flat.angle_deg.is_finite() && flat.angle_deg < 10.0,
        "frictionless heap {} ± {}",
        flat.angle_deg,
        flat.angle_sd_deg
    );
    let steep = repose::run(&material(0.8, 0.8, 0.8, 0.3), &o).unwrap();
    eprintln!(
        "heaps: {:.2} ± {:.2} (h {:.2} m), {:.2} ± {:.2} (h {:.2} m)",
        flat.angle_deg,
        flat.angle_sd_deg,
        flat.heap_height_m,
        steep.angle_deg,
        steep.angle_sd_deg,
        steep.heap_height_m
    );
    assert!(
        (22.0..=50.0).contains(&steep.angle_deg),
        "frictional heap {} ± {}",
        steep.angle_deg,
        steep.angle_sd_deg
    );
    assert!(steep.angle_deg > flat.angle_deg + 15.0);
    assert!(steep.heap_height_m > 2.0 * flat.heap_height_m);
}

/// A strongly cohesive bed keeps the cylinder's shape and the test says so instead of fitting
/// a flank. k 1e6 J/m³ at G 1e7: the contact pulls the pair to δ ≈ (πkR / (4/3 E*√R*))² ≈
/// 3.6 mm (7 % of R), F = πkRδ ≈ 0.56 kN per contact; Rumpf's tensile strength Zφ F/(πd²) ≈
/// 6·0.55·560/0.031 ≈ 60 kPa, seven times the ≈ 8 kPa weight of the settled ≈ 1 m column.
#[test]
fn cohesive_bed_stands_as_a_column_and_no_angle_is_reported() {
    let o = ReposeOptions {
        cylinder_diameters: 8.0,
        fill_diameters: 20.0,
        max_heap_settle_s: 1.0,
        ..Default::default()
    };
    let mut m = material(0.8, 0.8, 0.8, 0.3);
    m.cohesion_energy_density_j_m3 = 1e6;
    let e = repose::run(&m, &o).unwrap_err().to_string();
    assert!(e.contains("stood as a column"), "{e}");
}

/// A bed that cannot roll (μr 1: a sphere rolls only beyond ≈ 45°; coal–coal μ 1) on a
/// plate of μ slides as a block where tan θ = μ (Coulomb): steel plate μ 0.3 → 16.7°,
/// rubber μ 0.5 → 26.6°. Tolerance −2° … +3°: the speed criterion lags the onset by ≈ 1°
/// at 3 °/s (see tilt.rs), the contacts do not all reach the limit at once, and the bed's
/// front edge may let go a little early.
#[test]
fn bed_that_cannot_roll_slides_at_atan_mu() {
    let o = TiltOptions {
        bed_length_d: 14.0,
        bed_width_d: 10.0,
        bed_height_d: 4.0,
        max_deg: 40.0,
        ..Default::default()
    };
    let r = tilt::run(&material(1.0, 0.3, 0.5, 1.0), &o).unwrap();
    for b in &r.beds {
        eprintln!(
            "{}: slid at {:?}, ratio {:?}",
            b.plate, b.slide_deg, b.slip_share
        );
    }
    for (bed, mu) in r.beds.iter().zip([0.3f64, 0.5]) {
        let expect = mu.atan().to_degrees();
        let got = bed.slide_deg.expect("the bed slid");
        assert!(
            got > expect - 2.0 && got < expect + 3.0,
            "{} plate: slid at {got:.2}° vs atan {mu} = {expect:.2}°",
            bed.plate
        );
        // it slid on the plate as a block: the slip at the plate (vx − R ωy of the spheres
        // touching it) is most of the bed's speed (> 0.5; rolling on the bottom layer or
        // shearing above it gives ≈ 0)
        let share = bed.slip_share.unwrap();
        assert!(share > 0.5, "{} plate: slip share {share}", bed.plate);
    }
}

#[test]
fn bad_inputs_are_named_errors() {
    let mut m = material(0.5, 0.4, 0.6, 0.1);
    m.friction.mu_s_coal_steel = -0.1;
    let e = density::run(&m, &DensityOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("mu_s_coal_steel"), "{e}");
    let mut m = material(0.5, 0.4, 0.6, 0.1);
    m.time_step_fraction = 0.9;
    let e = tilt::run(&m, &TiltOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("time_step_fraction"), "{e}");
    let e = parse_tests("density,hardness").unwrap_err().to_string();
    assert!(e.contains("--tests") && e.contains("hardness"), "{e}");
    assert_eq!(
        parse_tests("wall,shear").unwrap(),
        vec![LabTest::Shear, LabTest::Wall]
    );
    let s = feeder_model::scenario::Scenario::default_builtin().unwrap();
    let e = resolve_material(&s, Some(f64::NAN), false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--scale"), "{e}");
    // the line fit the repose test uses recovers a known slope
    let pts: Vec<(f64, f64)> = (0..10).map(|i| (i as f64, 2.0 - 0.5 * i as f64)).collect();
    let (a, b, se) = line_fit(&pts).unwrap();
    assert!((a - 2.0).abs() < 1e-12 && (b + 0.5).abs() < 1e-12 && se < 1e-9);
}
