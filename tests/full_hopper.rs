//! The coarse full-hopper DEM (the `full-hopper` overburden option): static force balance of small
//! bins and hoppers, settled from a lattice fill. Tolerances from statics and Janssen's
//! slice balance, not from the code's output.

use feeder_dem::Friction;
use feeder_dem::full_hopper::{FullHopper, FullHopperResult, FullHopperSpec, WallFriction};

/// A small prismatic bin (α = 0, 1.2 m × 1.0 m, 2 m of R 0.06 m spheres, ≈ 1500). The
/// coal G is 1e7 Pa (Δt ∝ 1/√G): statics does not depend on the stiffness.
fn bin(walls: WallFriction) -> FullHopperSpec {
    FullHopperSpec {
        length_m: 1.2,
        outlet_width_m: 1.0,
        half_angle_rad: 0.0,
        wedge_height_m: 0.0,
        vertical_height_m: 2.0,
        surcharge_angle_rad: 0.0,
        radius_m: 0.06,
        radius_spread: 0.1,
        friction: Friction {
            mu_s_coal_coal: 0.5,
            mu_s_coal_steel: 0.45,
            mu_s_coal_rubber: 0.6,
            mu_r: 0.1,
        },
        side_walls: walls,
        end_walls: walls,
        coal_shear_modulus_pa: 1e7,
        time_step_fraction: 0.15,
        band_height_m: 0.5,
        extra_levels_m: vec![],
        top_up_rounds: 2,
        round_time_s: 0.6,
        settle_min_s: 0.6,
        settle_max_s: 2.0,
        ke_tolerance: 1e-4,
        average_s: 0.1,
        seed: 0,
        threads: 2,
        particle_density_kg_m3: None,
        cohesion_energy_density_j_m3: 0.0,
    }
}

fn run(spec: &FullHopperSpec) -> FullHopperResult {
    let mut h = FullHopper::new(spec).unwrap();
    let r = h.settle_and_measure(None).unwrap();
    assert_eq!(r.lost_kg, 0.0, "no particle may leave the hopper");
    assert!(r.particles > 500, "{} particles", r.particles);
    r
}

/// Janssen's slice balance in a prismatic bin: pv(H)/(γH) = (1 − e^(−x))/x,
/// x = K·μw·H/Rh with Rh = A/perimeter.
fn janssen_factor(k: f64, mu_w: f64, h: f64, l: f64, w: f64) -> f64 {
    let rh = l * w / (2.0 * (l + w));
    let x = k * mu_w * h / rh;
    (1.0 - (-x).exp()) / x
}

/// (a) Frictionless vertical walls can carry no vertical force: the floor carries the whole
/// weight (2 %: the residual motion and the seam edge contacts).
#[test]
fn frictionless_bin_floor_carries_the_weight() {
    let r = run(&bin(WallFriction::Frictionless));
    let ratio = r.floor_n / r.weight_n;
    assert!((ratio - 1.0).abs() < 0.02, "floor / weight = {ratio}");
    assert!(
        r.walls_n.abs() < 0.02 * r.weight_n,
        "walls {} N of {} N",
        r.walls_n,
        r.weight_n
    );
}

/// (b) With wall friction (coal–steel μ 0.45) the walls carry part of the weight: the floor
/// force is below the weight and pv at the bottom below hydrostatic (in a prismatic bin the
/// hydrostatic bottom pressure is W/A). The frictionless bin of (a) puts 1 ± 0.02 of the
/// weight on the floor, so "below" is asserted as < 0.97. Janssen's slice balance bounds it
/// from below: even a passive K = 1.5 with the full μw leaves `janssen_factor(1.5, …)` on
/// the floor. (Measured: 0.83 at a 1.73 m fill, i.e. K·μw ≈ 0.06 — the settled coarse packing has
/// a low lateral pressure ratio; Janssen with K 0.4 would give ≈ 0.6.)
#[test]
fn wall_friction_unloads_the_floor() {
    let spec = bin(WallFriction::Steel);
    let mut h = FullHopper::new(&spec).unwrap();
    let r = h.settle_and_measure(None).unwrap();
    assert_eq!(r.lost_kg, 0.0);
    // fill height from the particle tops (95th percentile), independent of the result
    let mut tops: Vec<f64> = h
        .world
        .positions()
        .iter()
        .zip(h.world.radii())
        .map(|(p, r)| p.z + r)
        .collect();
    tops.sort_by(|a, b| a.total_cmp(b));
    let fill_h = tops[(tops.len() as f64 * 0.95) as usize];
    assert!(fill_h > 1.0 && fill_h < 2.1, "fill height {fill_h}");
    let ratio = r.floor_n / r.weight_n;
    eprintln!("steel bin: fill height {fill_h:.2} m, floor / weight {ratio:.3}");
    assert!(ratio < 0.97, "floor / weight = {ratio}");
    let lower = janssen_factor(1.5, 0.45, fill_h, spec.length_m, spec.outlet_width_m);
    assert!(
        ratio > lower,
        "floor / weight = {ratio} below Janssen K 1.5: {lower}"
    );
    let hydro = r.profile[0].pv_hydrostatic_pa;
    let w_over_a = r.weight_n / (spec.length_m * spec.outlet_width_m);
    assert!(
        (hydro / w_over_a - 1.0).abs() < 0.02,
        "{hydro} vs W/A {w_over_a}"
    );
    assert!(
        r.pvod_pa < 0.97 * hydro,
        "pv bottom {} vs {hydro}",
        r.pvod_pa
    );
}

/// A small plane-flow hopper: α 25°, outlet 0.5 m, wedge 1.2 m, vertical 0.3 m, a 30° heap,
/// length 1 m, R 0.05 m (≈ 2500 spheres), steel walls.
fn small_hopper() -> FullHopperSpec {
    FullHopperSpec {
        length_m: 1.0,
        outlet_width_m: 0.5,
        half_angle_rad: 25f64.to_radians(),
        wedge_height_m: 1.2,
        vertical_height_m: 0.3,
        surcharge_angle_rad: 30f64.to_radians(),
        radius_m: 0.05,
        band_height_m: 0.3,
        extra_levels_m: vec![0.45],
        ..bin(WallFriction::Steel)
    }
}

/// (c) Static equilibrium of the banded hopper: the vertical support of every wall band plus
/// the floor force is the weight within 2 %; in the converging hopper with friction the
/// outlet pressure is far below the hydrostatic head.
#[test]
fn banded_walls_and_floor_carry_the_weight() {
    let spec = small_hopper();
    let r = run(&spec);
    let bands: f64 = r.bands.iter().map(|b| b.side_n + b.end_n).sum();
    let sum = bands + r.floor_n;
    assert!(
        (sum / r.weight_n - 1.0).abs() < 0.02,
        "bands {bands} + floor {} = {sum} vs weight {}",
        r.floor_n,
        r.weight_n
    );
    assert!(r.bands.len() >= 6, "{} bands", r.bands.len());
    // the inclined walls of every band inside the material hold material up
    for b in r
        .bands
        .iter()
        .filter(|b| b.z_hi_m <= spec.wedge_height_m + 1e-9)
    {
        assert!(b.side_n > 0.0, "band {b:?}");
    }
    // the profile at the floor is the floor force (same balance, evaluated at z = 0)
    let p0 = &r.profile[0];
    assert!(
        (p0.pv_dem_pa * spec.area_m2(0.0) - r.floor_n).abs() < 0.02 * r.weight_n,
        "{p0:?} vs floor {}",
        r.floor_n
    );
    assert!(
        r.pvod_pa < p0.pv_hydrostatic_pa,
        "pv outlet {} vs hydrostatic {}",
        r.pvod_pa,
        p0.pv_hydrostatic_pa
    );
    // the slice level was cut
    assert!(r.profile.iter().any(|p| (p.z_m - 0.45).abs() < 1e-9));
}

/// A bad spec names the field.
#[test]
fn bad_spec_names_the_field() {
    let mut s = small_hopper();
    s.radius_m = 0.3;
    let e = FullHopper::new(&s).unwrap_err().to_string();
    assert!(e.contains("radius_m"), "{e}");
    let mut s = small_hopper();
    s.half_angle_rad = -0.1;
    let e = FullHopper::new(&s).unwrap_err().to_string();
    assert!(e.contains("half_angle_rad"), "{e}");
}

fn cv014() -> (feeder_model::scenario::Scenario, feeder_dem::DemSettings) {
    let s =
        feeder_model::scenario::Scenario::load(std::path::Path::new("models/cv014.toml")).unwrap();
    let st = feeder_dem::DemSettings::from_scenario(&s).unwrap();
    (s, st)
}

/// The CV014 full hopper is Roberts' geometry: the wedge from the outlet wo (0.890 m) at
/// α 30° reaches D = 10.2 m after hw = (D − wo)/(2 tan α) = 8.063 m (seed Hh 8.10 m), then
/// H = 0.5 m of vertical walls and a 38° heap (Hs = D·tan φr/2 = 3.98 m); the profile is cut
/// at the slice-lid level 1.3 m.
#[test]
fn cv014_full_hopper_is_the_roberts_geometry() {
    let (s, st) = cv014();
    let spec = FullHopperSpec::from_scenario(&s, &st, 0.16).unwrap();
    let hw = (10.2 - 0.890) / (2.0 * 30f64.to_radians().tan());
    assert!((spec.wedge_height_m - hw).abs() < 1e-9);
    assert!(
        (hw - 8.10).abs() < 0.05,
        "Roberts' wedge vs the seed's Hh: {hw}"
    );
    assert!((spec.top_width_m() - 10.2).abs() < 1e-9);
    assert!((spec.vertical_height_m - 0.5).abs() < 1e-12);
    let hs = 10.2 * 38f64.to_radians().tan() / 2.0;
    assert!((spec.apex_m() - (hw + 0.5 + hs)).abs() < 1e-9);
    assert!((spec.length_m - 8.72).abs() < 1e-12);
    let levels = spec.levels_m();
    assert!(levels.iter().any(|z| (z - 1.3).abs() < 1e-9));
    assert!(levels.iter().any(|z| (z - hw).abs() < 1e-9));
    assert!(levels.windows(2).all(|w| w[1] > w[0]));
}

/// `overburden = "full-hopper"`: the slice's outlet-servo target pv(wo)·wo·Lh is the floor
/// force of the CV014 full hopper at rest, and that floor force is the weight minus the
/// wall support (static balance, 2 %). Slow: runs the ≈ 6 min full hopper when
/// out/dem-cv014/full-hopper holds no cached result (`feeder dem models/cv014.toml
/// --full-hopper` makes it), so #[ignore] (tests/run --slow).
#[test]
#[ignore]
fn full_hopper_overburden_targets_the_dem_outlet_load() {
    use feeder_dem::full_hopper::{DEFAULT_RADIUS_M, default_dir, run_or_load};
    let (mut s, _) = cv014();
    let mut d = s.dem.clone().unwrap();
    d.overburden = Some("full-hopper".into());
    s.dem = Some(d);
    let st = feeder_dem::DemSettings::from_scenario(&s).unwrap();
    let (law, _) = feeder_dem::overburden_law(&s, &st).unwrap().unwrap();
    let spec = FullHopperSpec::from_scenario(&s, &st, DEFAULT_RADIUS_M).unwrap();
    let (_, r, _) = run_or_load(&spec, &default_dir(&s), true, false, None).unwrap();
    let target = law.pressure_pa(st.outlet_width_m) * st.outlet_width_m * st.hopper_length_m;
    assert!(
        (target / r.floor_n - 1.0).abs() < 1e-9,
        "{target} vs {}",
        r.floor_n
    );
    assert!(((r.weight_n - r.walls_n) / r.floor_n - 1.0).abs() < 0.02);
}
