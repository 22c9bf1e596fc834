//! Feeder DEM physics on small cases: the overburden lid's pressure balance at rest
//! and mass conservation with discharge. Small boxes so the tests run in seconds; the
//! full-size runs are `feeder dem` / `feeder calibrate` (and the ignored test below).

use feeder_dem::config::{DemSettings, Friction, Overburden};
use feeder_dem::{FeederDem, FineShape, Part, RobertsPressure};

/// A 1 m × 0.6 m box-like hopper (outlet = skirt width, near-vertical walls, no ledges).
fn small(front_height_m: f64, mu_wall: f64) -> DemSettings {
    DemSettings {
        fidelity: "test".into(),
        hopper_length_m: 1.0,
        half_angle_rad: 0.5f64.to_radians(),
        belt_length_m: 3.0,
        belt_width_m: 1.0,
        tail_clearance_m: 0.2,
        outlet_width_m: 0.6,
        skirt_width_m: 0.6,
        front_height_m,
        side_height_m: 0.15,
        unmodified_side_height_m: 0.15,
        modification_length_m: 0.0,
        downstream_skirt_height_m: 0.5,
        discharge_distance_m: 0.6,
        slice_height_m: 0.5,
        fine_layer_m: 0.2,
        fine_radius_m: 0.05,
        coarse_radius_m: 0.05,
        radius_spread: 0.1,
        overburden: Overburden::Roberts,
        overburden_factor: 1.0,
        overburden_at_outlet: false,
        fine_shape: feeder_dem::FineShape::Spheres,
        time_step_fraction: 0.15,
        coal_shear_modulus_pa: feeder_dem::COAL_G_OPTIMISED_PA,
        fill_time_s: 3.0,
        ramp_time_s: 0.5,
        steady_time_s: 1.0,
        belt_speed_m_s: 0.7,
        friction: Friction {
            mu_s_coal_coal: 0.5,
            mu_s_coal_steel: mu_wall,
            mu_s_coal_rubber: 0.6,
            mu_r: 0.1,
        },
        friction_source: "test".into(),
        vtk_interval_s: 0.0,
        sample_interval_s: 0.01,
        threads: 1,
        fill_seed: feeder_dem::config::DEFAULT_FILL_SEED,
        resupply: false,
        particle_density_kg_m3: None,
        cohesion_energy_density_j_m3: 0.0,
        fill_top_up: false,
        overburden_width_m: None,
    }
}

/// A constant pressure (γ = 0, j → 0 in the Roberts law: pv = kFm·ps).
fn constant(p_pa: f64) -> RobertsPressure {
    RobertsPressure {
        kfm: 1.0,
        j: 1e-12,
        ps_pa: p_pa,
        gamma_n_m3: 0.0,
        d_m: 1.0,
        tan_alpha: 0.5f64.to_radians().tan(),
    }
}

/// The outlet servo's target is Roberts' pv(b)·b·Lh × factor at the load width b: `[dem]
/// overburden_width_m`, else the outlet width. Method 2 takes its load at the front width BF
/// (seed 8.2), so `overburden_width_m = BF` is the same target as the factor
/// pv(BF)·BF / (pv(wo)·wo) at the outlet width.
#[test]
fn outlet_servo_target_at_the_load_width() {
    // the CV014 Method 2 law (corrected ps): kFm 1.01566, j 1.21621, ps 21.209 kPa
    let law = RobertsPressure {
        kfm: 1.015_658,
        j: 1.216_209,
        ps_pa: 21_208.69,
        gamma_n_m3: 8826.0,
        d_m: 10.2,
        tan_alpha: 30f64.to_radians().tan(),
    };
    let mut st = small(0.3, 0.3);
    st.overburden_at_outlet = true;
    let lh = st.hopper_length_m;
    let wo = st.outlet_width_m;
    let at_wo = FeederDem::new(&st, Some(law))
        .unwrap()
        .outlet_target_n()
        .unwrap();
    assert!((at_wo - law.pressure_pa(wo) * wo * lh).abs() < 1e-6 * at_wo);
    let bf = 0.95;
    st.overburden_width_m = Some(bf);
    let at_bf = FeederDem::new(&st, Some(law))
        .unwrap()
        .outlet_target_n()
        .unwrap();
    let expect = law.pressure_pa(bf) * bf * lh;
    assert!(
        (at_bf - expect).abs() < 1e-6 * expect,
        "{at_bf} vs {expect}"
    );
    // Roberts' pv grows with the width (h = B / (2 tan α)): the wider reading carries more
    assert!(at_bf > at_wo);
    st.overburden_width_m = None;
    st.overburden_factor = expect / at_wo;
    let by_factor = FeederDem::new(&st, Some(law))
        .unwrap()
        .outlet_target_n()
        .unwrap();
    assert!((by_factor - at_bf).abs() < 1e-6 * at_bf);
    // the CV013/CV014 factor of the target-load calibration: pv(0.95)·0.95 / (pv(0.89)·0.89) = 1.1192
    let f = law.pressure_pa(0.95) * 0.95 / (law.pressure_pa(0.89) * 0.89);
    assert!((f - 1.1192).abs() < 5e-4, "{f}");
}

#[test]
fn lid_pressure_balance_at_rest() {
    // closed gate (front height 2 mm), frictionless walls: at rest the belt carries the
    // lid force plus the weight of the particles (vertical force balance of the bed), and
    // the lid force is the applied pressure × the hopper cross-section
    let p = 5000.0;
    let st = small(0.002, 0.0);
    let mut m = FeederDem::new(&st, Some(constant(p))).unwrap();
    m.set_belt_speed(0.0).unwrap();
    m.advance(3.5).unwrap();
    let _ = m.take_sample().unwrap();
    m.advance(0.5).unwrap();
    let s = m.take_sample().unwrap();
    let z = m.lid_heights_m()[0];
    let area = m.geometry.hopper_area_m2(z);
    let lid_force = s.lid_pressure_pa * area;
    let expected_lid = p * area;
    assert!(
        (lid_force - expected_lid).abs() < 0.02 * expected_lid,
        "lid {lid_force:.1} N vs p·A {expected_lid:.1} N"
    );
    let weight = m.world.total_mass_kg() * 9.81;
    let expected = expected_lid + weight;
    assert!(
        (s.fz_belt_n - expected).abs() < 0.02 * expected,
        "belt load {:.1} N vs p·A + W = {expected:.1} N (W {weight:.1} N)",
        s.fz_belt_n
    );
    // nothing left the closed box
    let (_, d, l) = m.mass_balance_kg().unwrap();
    assert_eq!((d, l), (0.0, 0.0));
}

#[test]
fn outlet_servo_puts_vf_through_the_outlet_at_rest() {
    // overburden_at = "outlet": the lid pressure is servoed so that the force through the
    // outlet plane (belt load − weight below the outlet − weight past the gate) is
    // Vf = p·BF·Lh. Frictionless walls: nothing arches, so the lid must carry p over its own
    // cross-section (gain = A_outlet / A_lid). Frictional walls (μ 0.6): the walls take part
    // of the lid force, so the gain must exceed that and Vf must still arrive (± 2 %).
    let p = 5000.0;
    let mut gain_frictionless = f64::NAN;
    for mu_wall in [0.0, 0.6] {
        let mut st = small(0.002, mu_wall);
        st.overburden_at_outlet = true;
        let mut m = FeederDem::new(&st, Some(constant(p))).unwrap();
        m.set_belt_speed(0.0).unwrap();
        m.advance(4.0).unwrap();
        let _ = m.take_sample().unwrap();
        m.advance(0.5).unwrap();
        let s = m.take_sample().unwrap();
        let vf = p * st.outlet_width_m * st.hopper_length_m;
        assert!(
            (s.outlet_load_n - vf).abs() < 0.02 * vf,
            "μ wall {mu_wall}: outlet load {:.1} N vs Vf {vf:.1} N (gain {:.3})",
            s.outlet_load_n,
            s.lid_gain
        );
        // weight split: everything is under the hopper (closed gate)
        let w = m.world.total_mass_kg() * 9.81;
        assert!(s.w_downstream_n < 1e-6 * w);
        assert!(s.w_below_outlet_n > 0.0 && s.w_below_outlet_n < w);
        if mu_wall == 0.0 {
            // frictionless: Vf = lid force + weight of the slice above the outlet plane
            let z = m.lid_heights_m()[0];
            let lid_force = s.lid_pressure_pa * m.geometry.hopper_area_m2(z);
            let expected = vf - (w - s.w_below_outlet_n);
            assert!(
                (lid_force - expected).abs() < 0.03 * vf,
                "frictionless: lid force {lid_force:.1} N vs Vf − W_above {expected:.1} N"
            );
            gain_frictionless = s.lid_gain;
        } else {
            assert!(
                s.lid_gain > 1.05 * gain_frictionless,
                "μ wall 0.6: gain {:.3} should exceed the frictionless {gain_frictionless:.3} (arching)",
                s.lid_gain
            );
        }
    }
}

#[test]
fn resupply_keeps_the_slice_full_and_conserves_mass() {
    // [dem] resupply: with the belt draining the box, each lid segment that has gone one
    // coarse layer (d = 2.06 R) below its height at belt start gets a layer of spheres, so
    // it never ends far below that height; without resupply the same run drains the lid
    // further. Mass: inserted (fill + resupply) = in system + discharged + lost.
    let run = |resupply: bool| {
        let mut st = small(0.3, 0.4);
        // a slice deep enough for the lid to go several layers down
        st.slice_height_m = 0.9;
        st.resupply = resupply;
        let mut m = FeederDem::new(&st, Some(constant(2000.0))).unwrap();
        m.set_belt_speed(0.0).unwrap();
        m.advance(2.5).unwrap();
        m.set_belt_speed(0.7).unwrap();
        let home = m.lid_heights_m();
        m.advance(3.0).unwrap();
        let z = m.lid_heights_m();
        let s = m.take_sample().unwrap();
        (st, m, home, z, s)
    };
    let (st, m, home, z, s) = run(true);
    let d = 2.0 * st.coarse_radius_m * 1.03;
    let (sys, dis, lost) = m.mass_balance_kg().unwrap();
    assert!(m.resupplied_kg > 0.0, "nothing resupplied");
    assert!((s.resupplied_kg - m.resupplied_kg).abs() < 1e-9);
    assert!(
        (sys + dis + lost - m.inserted_kg).abs() < 1e-6 * m.inserted_kg,
        "mass: in system {sys:.2} + discharged {dis:.2} + lost {lost:.2} vs inserted {:.2} kg",
        m.inserted_kg
    );
    for (zk, hk) in z.iter().zip(&home) {
        // one layer before a refill, plus what the lid sinks while the new layer settles
        assert!(
            *zk > hk - 2.0 * d,
            "lid at {zk:.3} m, started at {hk:.3} m (layer {d:.3} m)"
        );
    }
    let (_, m0, home0, z0, _) = run(false);
    let drop = |z: &[f64], h: &[f64]| z.iter().zip(h).map(|(a, b)| b - a).fold(0.0, f64::max);
    assert!(
        drop(&z0, &home0) > drop(&z, &home) + 0.5 * d,
        "without resupply the lid should drain deeper: {:.3} vs {:.3} m",
        drop(&z0, &home0),
        drop(&z, &home)
    );
    assert_eq!(m0.resupplied_kg, 0.0);
}

#[test]
fn fill_top_up_fills_a_broad_grading_as_deep_as_a_narrow_one() {
    // [dem] fill_top_up: radii 0.6–1.0 R (radius_spread 0.4) on the lattice of the largest
    // diameter insert ≈ 54 % of the volume of equal spheres (E[s³] = (1 − 0.6⁴)/1.6), so
    // without the top-up the bed settles deeper below the top of the slice than the narrow
    // grading's (0.9–1.0 R, 86 %), and either settles far (the loose lattice compacts and
    // fills the skirt channel). The top-up rounds refill what the settling left: the broad
    // bed ends as high as the topped-up narrow one within one lattice layer, and less than
    // half as far down as the narrow one without. The top-up stops at half the fill, and
    // the mass balance holds (closed gate: inserted = in system)
    let run = |spread: f64, top_up: bool| {
        let mut st = small(0.002, 0.4);
        st.slice_height_m = 0.9;
        st.radius_spread = spread;
        st.fill_top_up = top_up;
        st.fill_time_s = 8.0;
        let mut m = FeederDem::new(&st, Some(constant(2000.0))).unwrap();
        let home = m.lid_heights_m();
        m.set_belt_speed(0.0).unwrap();
        m.advance(0.5 * st.fill_time_s + 0.1).unwrap();
        let half = m.topped_up_kg;
        m.advance(0.5 * st.fill_time_s - 0.1).unwrap();
        let drop = m
            .lid_heights_m()
            .iter()
            .zip(&home)
            .map(|(z, h)| h - z)
            .fold(0.0, f64::max);
        (m, drop, half)
    };
    let d = 2.0 * 0.05 * 1.03;
    let (narrow, drop_narrow, _) = run(0.1, false);
    let (broad, drop_broad, _) = run(0.4, false);
    let (topped, drop_topped, half) = run(0.4, true);
    let (narrow_topped, drop_narrow_topped, _) = run(0.1, true);
    eprintln!(
        "lid drop: narrow {drop_narrow:.3} m, broad {drop_broad:.3} m, topped up: narrow \
         {drop_narrow_topped:.3} m, broad {drop_topped:.3} m; mass {:.1} / {:.1} / {:.1} / \
         {:.1} kg",
        narrow.inserted_kg, broad.inserted_kg, narrow_topped.inserted_kg, topped.inserted_kg
    );
    assert!(
        drop_broad > drop_narrow + 2.0 * d,
        "the broad grading's lattice should settle deeper: {drop_broad:.3} vs {drop_narrow:.3} m"
    );
    assert!(
        (drop_topped - drop_narrow_topped).abs() < d,
        "topped up, the broad bed should stand as high as the narrow one: lid drop \
         {drop_topped:.3} vs {drop_narrow_topped:.3} m (layer {d:.3} m)"
    );
    assert!(
        drop_topped < 0.5 * drop_narrow,
        "topped up {drop_topped:.3} m vs the narrow lattice alone {drop_narrow:.3} m"
    );
    assert_eq!(broad.topped_up_kg, 0.0);
    assert!(topped.topped_up_kg > 0.0);
    assert_eq!(topped.topped_up_kg, half, "topped up after half the fill");
    assert_eq!(topped.resupplied_kg, 0.0);
    let (sys, dis, lost) = topped.mass_balance_kg().unwrap();
    assert!(
        (sys - topped.inserted_kg).abs() < 1e-6 * topped.inserted_kg && dis == 0.0 && lost == 0.0,
        "mass: in system {sys:.2} + discharged {dis:.2} + lost {lost:.2} vs inserted {:.2} kg",
        topped.inserted_kg
    );
}

#[test]
fn clump_fine_layer_conserves_mass() {
    // 3-sphere clumps in the fine layer: the mass inserted equals the clump union masses, and
    // with the belt running every kilogram stays in the system, is discharged, or is lost
    let mut st = small(0.3, 0.4);
    st.fine_shape = feeder_dem::FineShape::Clumps;
    st.fine_layer_m = 0.5;
    let mut m = FeederDem::new(&st, Some(constant(2000.0))).unwrap();
    assert!(m.world.body_count() > 10, "no clumps inserted");
    let t = feeder_dem::model::coal_clump(1.0).unwrap();
    // union of three unit spheres on a triangle of circumradius 0.5 (they overlap pairwise
    // and all three near the centroid): midpoint-grid volume over the bounding box
    let c: Vec<[f64; 2]> = (0..3)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 3.0;
            [0.5 * a.cos(), 0.5 * a.sin()]
        })
        .collect();
    let n = 240;
    let h = 3.2 / n as f64;
    let mut inside = 0u64;
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let (x, y, z) = (
                    -1.6 + (i as f64 + 0.5) * h,
                    -1.6 + (j as f64 + 0.5) * h,
                    -1.6 + (k as f64 + 0.5) * h,
                );
                if c.iter()
                    .any(|q| (x - q[0]).powi(2) + (y - q[1]).powi(2) + z * z <= 1.0)
                {
                    inside += 1;
                }
            }
        }
    }
    let v = inside as f64 * h.powi(3);
    assert!(
        (t.volume_m3 - v).abs() < 0.01 * v,
        "clump volume {} vs {v}",
        t.volume_m3
    );
    assert!((t.bounding_radius_m() - 1.5).abs() < 2e-3);
    let inserted = m.inserted_kg;
    assert!((m.world.total_mass_kg() - inserted).abs() < 1e-9 * inserted);
    m.set_belt_speed(0.0).unwrap();
    m.advance(1.0).unwrap();
    m.set_belt_speed(0.7).unwrap();
    m.advance(2.0).unwrap();
    let (sys, dis, lost) = m.mass_balance_kg().unwrap();
    assert!(dis > 0.02 * inserted, "discharged only {dis:.1} kg");
    assert!(
        (sys + dis + lost - inserted).abs() < 1e-9 * inserted,
        "inserted {inserted} != {sys} + {dis} + {lost}"
    );
}

#[test]
fn tetra_and_rod_fine_layers_insert_whole_clumps_and_settle_without_loss() {
    // the two interlocking shapes: every body carries its template's spheres, the mass in the
    // world is the mass inserted, and after a second of settling every kilogram is in the
    // system or discharged, none lost from the domain
    for shape in [FineShape::TetraClumps, FineShape::RodClumps] {
        let mut st = small(0.3, 0.4);
        st.fine_shape = shape;
        st.fine_layer_m = 1.0;
        st.fine_radius_m = 0.035;
        let mut m = FeederDem::new(&st, Some(constant(2000.0))).unwrap();
        let bodies = m.world.body_count();
        assert!(bodies > 10, "{shape:?}: only {bodies} clumps inserted");
        // the coarse layer above is of single spheres; every clumped sphere is one of a
        // whole clump
        let clumped = (0..m.world.sphere_count())
            .filter(|&i| m.world.body_of(i).is_some())
            .count();
        assert_eq!(clumped, bodies * shape.spheres(), "{shape:?}");
        let inserted = m.inserted_kg;
        assert!((m.world.total_mass_kg() - inserted).abs() < 1e-9 * inserted);
        m.set_belt_speed(0.0).unwrap();
        m.advance(1.0).unwrap();
        let (sys, dis, lost) = m.mass_balance_kg().unwrap();
        assert!(
            (sys + dis + lost - inserted).abs() < 1e-9 * inserted && lost == 0.0,
            "{shape:?}: inserted {inserted} vs in system {sys} + discharged {dis} + lost {lost}"
        );
    }
}

#[test]
fn mass_is_conserved_with_discharge() {
    // open front (0.3 m), belt running: every inserted kilogram is in the system, in the
    // discharge region's count, or counted as lost
    let st = small(0.3, 0.4);
    let mut m = FeederDem::new(&st, Some(constant(2000.0))).unwrap();
    let inserted = m.inserted_kg;
    assert!(inserted > 100.0);
    m.set_belt_speed(0.0).unwrap();
    m.advance(1.0).unwrap();
    m.set_belt_speed(0.7).unwrap();
    m.advance(2.5).unwrap();
    let (sys, dis, lost) = m.mass_balance_kg().unwrap();
    assert!(
        dis > 0.05 * inserted,
        "the running belt discharged only {dis:.1} kg"
    );
    assert!(
        (sys + dis + lost - inserted).abs() < 1e-9 * inserted,
        "inserted {inserted} != {sys} + {dis} + {lost}"
    );
    let s = m.take_sample().unwrap();
    assert!(s.shear_belt_n > 0.0, "the moving belt must be resisted");
    let _ = Part::Belt;
}

/// Full default start-up of CV014 (fill 10 s, ramp 4 s, steady 4 s: ≈ 12 min alone on 2 cores), its
/// steady window (15–18 s) the one of the calibration runs in docs/calibrate.md. Asserted:
/// the shear against the seed's analytical methods, the shear zone against Method 2 and the
/// belt's friction, the stream past the gate carried at belt speed, and mass conservation.
/// Run with `tests/run --slow`.
#[test]
#[ignore = "heavy: full-size DEM start-up, run by tests/run --slow"]
fn cv014_full_startup_runs() {
    let s = feeder_model::scenario::Scenario::builtin("models/cv014.toml").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let r = feeder_dem::run::run_startup(
        &s,
        &feeder_dem::run::RunOptions {
            out_dir: dir.path().to_path_buf(),
            use_cache: false,
            progress: false,
            write_vtk: false,
            steady_time_s: Some(4.0),
        },
    )
    .unwrap();
    eprintln!(
        "CV014: shear {:.2} kN, liners {:.2} kN, capacity {:.0} t/h, stream {:?}, window {:?}",
        r.shear_steady_kn,
        r.liners_steady_kn,
        r.capacity_tph,
        r.gate_stream_steady,
        r.steady_window_s
    );
    // The steady shear within the seed's own analytical band, Method 2 seed-literal 81.24 kN
    // to Method 1 94.31 kN (reference-data §3), widened by twice the fill-to-fill scatter of
    // one run's steady mean: SD 1.87 kN of the three replicate fills at one friction
    // (88.66, 85.29, 88.39 kN over 15–18 s, docs/calibrate.md). Neither bound comes from
    // this model's output.
    let sd_fill_kn = 1.87;
    let (lo, hi) = (81.24 - 2.0 * sd_fill_kn, 94.31 + 2.0 * sd_fill_kn);
    assert!(
        (lo..=hi).contains(&r.shear_steady_kn),
        "steady shear {:.2} kN outside the analytical band {lo:.2}–{hi:.2} kN",
        r.shear_steady_kn
    );
    // the shear zone beside Method 2: Vf = pvod·BF·Lh at the seed's BF 0.95 m (pvod 14.894
    // kPa, corrected surcharge); the servo's target is the same load, `overburden_width_m` 0.95
    let z = r
        .shear_zone
        .expect("the default scenario has an overburden");
    assert!(
        (z.method2_vf_kn - 14.894 * 0.95 * 8.72).abs() < 0.05,
        "{z:?}"
    );
    let target = z.outlet_target_kn.expect("outlet servo");
    assert!((target - 14.894 * 0.95 * 8.72).abs() < 0.05, "{z:?}");
    // the belt cannot drag the coal harder than its friction on the coal it carries
    let mu_belt = r.friction.mu_s_coal_rubber * r.belt_load_steady_kn / z.outlet_load_steady_kn;
    assert!(z.dem_mu_e > 0.0 && z.dem_mu_e < mu_belt, "{z:?}");
    // Capacity = belt speed × stream cross-section × bulk density: past the gate the coal
    // rides on the belt (coal–rubber μ 1.26 holds it against the skirts' drag), so the
    // stream's mass-weighted speed is the belt's. Only the particles touching the skirts slip:
    // two layers of one diameter (0.1 m) of the 1.765 m channel, 11 % of the section, so even
    // at three quarters of the belt speed they lower the mean by less than 3 %; the mean
    // cannot exceed the belt speed beyond the slab's sampling of particles in flight (0.5 %).
    // The window means of h and ρ̄ (ρ̄ = slab mass / (L·Bs·h) per sample) multiply to the
    // mean slab mass within their covariance, a few tenths of a per cent for a bed height
    // that scatters by ± 5 %.
    let g = r.gate_stream_steady;
    let v_belt = s.outlet.belt_speed_m_s;
    let plug = g.bulk_density_kg_m3 * s.outlet.skirt_width_m * g.bed_height_m * v_belt * 3.6;
    assert!(
        r.capacity_tph > 0.97 * plug && r.capacity_tph < 1.005 * plug,
        "capacity {:.0} t/h vs ρ̄·Bs·h·v_belt {plug:.0} t/h ({g:?})",
        r.capacity_tph
    );
    // mass conservation: every inserted kilogram is in the system, discharged or lost
    let (a, b, c) = r.mass_balance_kg;
    assert!((a + b + c - r.inserted_t * 1e3).abs() < 1e-6 * r.inserted_t * 1e3);
}

/// `[dem] fill_seed`: another seed is another packing of the same settings (replicate
/// runs), the default seed is the packing every earlier fill had, and a seed is reproducible.
#[test]
fn fill_seed_gives_an_independent_reproducible_packing() {
    let st = small(0.3, 0.45);
    let positions = |seed: u64| {
        let mut s = st.clone();
        s.fill_seed = seed;
        let m = FeederDem::new(&s, Some(constant(2000.0))).unwrap();
        m.world.positions().to_vec()
    };
    let a = positions(feeder_dem::config::DEFAULT_FILL_SEED);
    let a2 = positions(feeder_dem::config::DEFAULT_FILL_SEED);
    let b = positions(12345);
    assert!(!a.is_empty());
    assert_eq!(a, a2, "the same seed must give the same packing");
    // the jitter differs: (almost) every particle of the same lattice site moves
    let n = a.len().min(b.len());
    let moved = (0..n).filter(|&i| (a[i] - b[i]).norm() > 1e-6).count();
    assert!(moved as f64 > 0.9 * n as f64, "{moved} of {n} moved");
}

/// `[dem] particle_density_kg_m3`: the same fill (same spheres, same places) with every
/// sphere's mass m = ρp·(4/3)πR³ scaled by the stated density, the data-sheet 1357 kg/m³
/// when it is absent, and the Rayleigh time step Δt ∝ √ρp (T_R = πR√(ρ/G)/(0.1631ν + 0.8766)).
#[test]
fn particle_density_scales_the_mass_inserted() {
    let st = small(0.3, 0.45);
    let build = |rho: Option<f64>| {
        let mut s = st.clone();
        s.particle_density_kg_m3 = rho;
        FeederDem::new(&s, Some(constant(2000.0))).unwrap()
    };
    let base = build(None);
    let sheet = build(Some(1357.0));
    let heavy = build(Some(2.0 * 1357.0));
    assert!(base.inserted_count > 100);
    assert_eq!(base.inserted_count, heavy.inserted_count);
    assert_eq!(base.world.positions(), heavy.world.positions());
    // volume of the spheres inserted, independently of the code's masses
    let volume: f64 = base
        .world
        .radii()
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
        .sum();
    assert!(
        (base.inserted_kg - 1357.0 * volume).abs() < 1e-9 * base.inserted_kg,
        "default: {} kg vs 1357 × {volume} m³",
        base.inserted_kg
    );
    assert!((sheet.inserted_kg - base.inserted_kg).abs() < 1e-9 * base.inserted_kg);
    assert!(
        (heavy.inserted_kg / base.inserted_kg - 2.0).abs() < 1e-9,
        "{} vs {}",
        heavy.inserted_kg,
        base.inserted_kg
    );
    let ratio = heavy.time_step_s() / base.time_step_s();
    assert!((ratio - 2f64.sqrt()).abs() < 1e-9, "Δt ratio {ratio}");
}

/// `[dem] particle_density_kg_m3` in a scenario: a bad value is an error naming the key and
/// the file; a good one reaches the feeder DEM, the full-hopper DEM and `feeder lab`; absent,
/// every one of them uses the data sheet's 1357 kg/m³ (seed Table 12).
#[test]
fn particle_density_key_is_checked_and_reaches_every_model() {
    use feeder_dem::full_hopper::FullHopperSpec;
    use feeder_dem::lab::LabMaterial;
    use feeder_model::scenario::{Origin, Scenario};
    // the shipped file states ρp (the calibration's 1662.5); without that line it is absent
    let shipped = include_str!("../models/cv014.toml");
    let base: String = shipped
        .lines()
        .filter(|l| !l.starts_with("particle_density_kg_m3"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_eq!(base.lines().count() + 1, shipped.lines().count());
    let base = base.as_str();
    let anchor = "fill_time_s = 10.0";
    assert!(base.contains(anchor));
    for bad in ["0.0", "-1357.0", "nan", "inf"] {
        let text = base.replace(anchor, &format!("{anchor}\nparticle_density_kg_m3 = {bad}"));
        let e = Scenario::from_toml(&text, Origin::Builtin("density-test.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("dem.particle_density_kg_m3") && e.contains("density-test.toml"),
            "{bad}: {e}"
        );
    }
    let plain = Scenario::from_toml(base, Origin::Builtin("models/cv014.toml")).unwrap();
    let st = DemSettings::from_scenario(&plain).unwrap();
    assert_eq!(st.particle_density_kg_m3, None);
    assert_eq!(st.coal_density_kg_m3(), 1357.0);
    assert_eq!(LabMaterial::from_settings(&st).coal_density_kg_m3(), 1357.0);
    let text = base.replace(
        anchor,
        &format!("{anchor}\nparticle_density_kg_m3 = 1879.4"),
    );
    let s = Scenario::from_toml(&text, Origin::Builtin("models/cv014.toml")).unwrap();
    let st = DemSettings::from_scenario(&s).unwrap();
    assert_eq!(st.particle_density_kg_m3, Some(1879.4));
    assert_eq!(st.coal_density_kg_m3(), 1879.4);
    let lab = LabMaterial::from_settings(&st);
    assert_eq!(lab.coal_density_kg_m3(), 1879.4);
    lab.check().unwrap();
    let fh = FullHopperSpec::from_scenario(&s, &st, 0.16).unwrap();
    assert_eq!(fh.coal_density_kg_m3(), 1879.4);
    let fh0 =
        FullHopperSpec::from_scenario(&plain, &DemSettings::from_scenario(&plain).unwrap(), 0.16)
            .unwrap();
    assert_eq!(fh0.coal_density_kg_m3(), 1357.0);
    assert_ne!(
        feeder_dem::full_hopper::cache_key(&fh),
        feeder_dem::full_hopper::cache_key(&fh0)
    );
}

/// A belt run restored from the fill's checkpoint gives the same digits as the run that
/// wrote it, on one thread and on two: the engine sums every force in an order fixed by its
/// lists, and the checkpoint keeps the model's own stepping state (the sample accumulator,
/// the outlet servo's accumulator, the resupply's step counter, the top-up's progress).
/// Exact equality is the property: any rounding difference grows chaotically in a granular
/// flow, so a tolerance would hide the loss of reproducibility, not allow for it.
#[test]
fn a_run_restored_from_its_checkpoint_gives_the_same_digits() {
    let mut st = small(0.3, 0.45);
    st.threads = 2;
    st.resupply = true;
    st.fill_top_up = true;
    st.overburden_at_outlet = true;
    let law = Some(constant(2000.0));
    // the samples, and every particle's position as bits
    let belt_run = |m: &mut FeederDem| -> (Vec<feeder_dem::Sample>, Vec<[u64; 3]>) {
        m.set_belt_speed(0.7).unwrap();
        let mut out = vec![];
        for _ in 0..3 {
            m.advance(0.2).unwrap();
            out.push(m.take_sample().unwrap());
        }
        let x = m.world.positions().iter();
        (out, x.map(|x| [x.x, x.y, x.z].map(f64::to_bits)).collect())
    };
    let mut m = FeederDem::new(&st, law).unwrap();
    m.set_belt_speed(0.0).unwrap();
    m.advance(0.4).unwrap();
    m.take_sample().unwrap();
    // saved between two samples, with the accumulators part-way
    m.advance(0.05).unwrap();
    let bytes = m.save().unwrap();
    let (continued, x_continued) = belt_run(&mut m);
    assert!(continued[2].shear_belt_n > 0.0, "the belt carries the bed");
    for threads in [2, 1] {
        let mut s = st.clone();
        s.threads = threads;
        let (restored, x_restored) = belt_run(&mut FeederDem::load(&bytes, &s, law).unwrap());
        // Debug prints every f64 to its shortest round-trip form: equal text, equal bits
        assert_eq!(
            format!("{continued:?}"),
            format!("{restored:?}"),
            "restored on {threads} thread(s)"
        );
        assert!(
            x_continued == x_restored,
            "positions on {threads} thread(s)"
        );
    }
}
