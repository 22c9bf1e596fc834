//! Tests of the shear cell: Mohr circle and locus algebra, slab volumes, option checks.

use super::*;

#[test]
fn options_sized_for_clumps_hold_them_and_leave_the_spheres_as_they_were() {
    crate::test_support::workspace_cwd();
    let sc = feeder_model::scenario::Scenario::default_builtin().unwrap();
    let st = crate::DemSettings::from_scenario(&sc).unwrap();
    let spheres = LabMaterial::from_settings(&st);
    assert_eq!(
        ShearCellOptions::sized_for(&spheres).wall_bed_height_m,
        ShearCellOptions::default().wall_bed_height_m
    );
    assert!(
        ShearCellOptions::sized_for(&spheres)
            .validate(&spheres)
            .is_ok()
    );
    // 3-sphere clumps of the same spheres span 0.15 m: the default wall bed (0.35 m) is
    // short of the vanes + 2 clump diameters and is refused naming the field; sized, both
    // cells pass with the spheres' margins
    let clumps = LabMaterial {
        shape: crate::FineShape::Clumps,
        ..spheres
    };
    let e = ShearCellOptions::default()
        .validate(&clumps)
        .unwrap_err()
        .to_string();
    assert!(e.contains("wall_bed_height_m"), "{e}");
    let o = ShearCellOptions::sized_for(&clumps);
    assert!(o.validate(&clumps).is_ok());
    assert!((o.wall_bed_height_m - (0.1 + 2.5 * 0.15)).abs() < 1e-9);
    assert!((o.bed_height_m - (0.2 + 3.0 * 0.15)).abs() < 1e-9);
    // rods of the same spheres span 4 radii = 0.2 m
    let rods = LabMaterial {
        shape: crate::FineShape::RodClumps,
        ..spheres
    };
    let o = ShearCellOptions::sized_for(&rods);
    assert!(o.validate(&rods).is_ok());
    assert!((o.wall_bed_height_m - (0.1 + 2.5 * 0.2)).abs() < 1e-9);
}

#[test]
fn mohr_circle_of_a_line_through_the_origin_gives_delta_equal_phi() {
    for phi in [10.0f64, 30.0, 40.0, 57.0] {
        let t = phi.to_radians().tan();
        let (s1, s2, d) = mohr_delta(10e3, 10e3 * t, t);
        assert!((d - phi).abs() < 1e-9, "{phi}: {d}");
        // sin δ = (σ1 − σ2)/(σ1 + σ2)
        let d2 = ((s1 - s2) / (s1 + s2)).asin().to_degrees();
        assert!((d2 - phi).abs() < 1e-9);
    }
}

#[test]
fn locus_with_cohesion_gives_delta_above_phi() {
    // τ = 1 kPa + σ tan 30°: the EYL through the origin is steeper than the YL
    let t = 30f64.to_radians().tan();
    let pts: Vec<(f64, f64)> = [5e3, 15e3, 30e3]
        .iter()
        .map(|&s| (s, 1e3 + s * t))
        .collect();
    let l = effective_yield_locus(&pts).unwrap();
    assert!((l.phi_deg - 30.0).abs() < 1e-9 && (l.intercept_pa - 1e3).abs() < 1e-6);
    // at σ = 5 kPa by hand: s = σ + τ tanφ, R = τ/cosφ
    let tau = 1e3 + 5e3 * t;
    let s = 5e3 + tau * t;
    let r = tau / 30f64.to_radians().cos();
    let d = (r / s).asin().to_degrees();
    assert!((l.delta_levels_deg[0] - d).abs() < 1e-9);
    assert!(l.delta_levels_deg.iter().all(|&d| d > 30.0));
    // falling with the stress level (the cohesion matters less)
    assert!(l.delta_levels_deg[0] > l.delta_levels_deg[2]);
    assert!(l.delta_spread_deg > 0.0);
}

#[test]
fn sphere_slab_volumes_add_up() {
    let r = 0.05;
    let v = dem::sphere_volume_m3(r);
    assert!((sphere_slab_volume_m3(0.0, r, -1.0, 1.0) - v).abs() < 1e-15);
    // hemisphere
    assert!((sphere_slab_volume_m3(0.0, r, 0.0, 1.0) - 0.5 * v).abs() < 1e-15);
    let parts: f64 = (0..7)
        .map(|k| sphere_slab_volume_m3(0.013, r, -0.1 + 0.03 * k as f64, -0.07 + 0.03 * k as f64))
        .sum();
    assert!((parts - v).abs() < 1e-15);
}

#[test]
fn vane_distance_is_perpendicular_distance() {
    let n = 4; // vanes at 45°, 135°, ...
    let p = Vec3::new(1.0, 0.0, 0.0); // 45° from the vane at 45°
    assert!((vane_distance(p, n) - 45f64.to_radians().sin()).abs() < 1e-12);
    let a = 45f64.to_radians() + 0.01;
    let q = Vec3::new(a.cos(), a.sin(), 0.3);
    assert!((vane_distance(q, n) - 0.01f64.sin()).abs() < 1e-12);
}

#[test]
fn block_stats_of_a_constant_and_a_ramp() {
    let (m, se, dr) = block_stats(&[2.0; 100]);
    assert!(m == 2.0 && se == 0.0 && dr == 0.0);
    let ramp: Vec<f64> = (0..100).map(|k| 1.0 + k as f64 / 100.0).collect();
    let (_, _, dr) = block_stats(&ramp);
    assert!(dr > 0.3 && dr < 0.4);
}
