//! Facilities a LIGGGHTS user sets a feeder up with: time-averaged wall forces, mass-flow
//! counters, a fill to a target volume fraction, resetting wall contact history, wall names
//! across a checkpoint restart. Every expected value comes from theory or from an independent
//! count of the particles, never from the engine's own figures.

mod common;
use common::fingerprint;
use std::f64::consts::PI;

use dem::{
    FlowSurface, Interaction, Material, MaterialId, MaterialTable, PackSpec, ParticleSpec, Plane,
    Region, Shape, SizeDistribution, TriMesh, Vec3, WallId, World, WorldConfig,
};

const RHO: f64 = 1357.0;
const G_Z: f64 = -9.81;

struct Mats {
    coal: MaterialId,
    steel: MaterialId,
    /// Frictionless wall material (no tangential or rolling force).
    glass: MaterialId,
}

fn coal() -> Material {
    Material::new("coal", 0.2, 1e6, RHO)
}

/// Coal spheres, steel walls (e 0.25, μ 0.5, μr 0.3) and frictionless "glass" walls.
fn world(lo: Vec3, hi: Vec3) -> (World, Mats) {
    let mut t = MaterialTable::new();
    let coal_id = t.add_material(coal()).unwrap();
    let steel = t.add_material(Material::steel()).unwrap();
    let glass = t
        .add_material(Material::new("glass", 0.3, 7.7e10, 2500.0))
        .unwrap();
    let ids = [coal_id, steel, glass];
    for a in ids {
        for b in ids {
            let frictionless = a == glass || b == glass;
            let i = if frictionless {
                Interaction::new(0.25, 0.0, 0.0)
            } else {
                Interaction::new(0.25, 0.5, 0.3)
            };
            t.set_interaction(a, b, i).unwrap();
        }
    }
    let dt = 0.15 * coal().rayleigh_time_s(0.03);
    let w = World::new(WorldConfig::new(lo, hi, dt), t).unwrap();
    (
        w,
        Mats {
            coal: coal_id,
            steel,
            glass,
        },
    )
}

fn spheres(d: SizeDistribution, material: MaterialId) -> ParticleSpec {
    ParticleSpec {
        shape: Shape::Sphere(d),
        material,
    }
}

fn fill(w: &mut World, min: Vec3, max: Vec3, p: ParticleSpec, count: usize, seed: u64) {
    let r = w
        .fill(&dem::FillSpec {
            region: Region::Box { min, max },
            particle: p,
            count,
            velocity_m_s: Vec3::zeros(),
            seed,
            attempts_per_particle: 500,
        })
        .unwrap();
    assert_eq!(r.inserted, count, "test set-up: fill incomplete");
}

/// z-momentum Σ m v_z of the free spheres \[kg m/s\].
/// 150 coal spheres of radius 0.03–0.04 m filled into the bin's inner 0.56 m square from
/// 0.05 m up to `top_m`.
fn bed(w: &mut World, m: &Mats, top_m: f64, seed: u64) {
    let p = spheres(
        SizeDistribution::Uniform {
            min: 0.03,
            max: 0.04,
        },
        m.coal,
    );
    fill(
        w,
        Vec3::new(-0.28, -0.28, 0.05),
        Vec3::new(0.28, 0.28, top_m),
        p,
        150,
        seed,
    );
}

fn momentum_z(w: &World) -> f64 {
    (0..w.sphere_count())
        .map(|i| w.mass_of(i) * w.velocities()[i].z)
        .sum()
}

/// z contact force on all spheres Σ F_z (gravity excluded; pair forces cancel) \[N\].
fn contact_force_z(w: &World) -> f64 {
    w.forces().iter().map(|f| f.z).sum()
}

/// Floor (steel, z = 0) and four frictionless side walls at ±`half` (x, y).
fn bin(w: &mut World, m: &Mats, half: f64) -> (WallId, Vec<WallId>) {
    let floor = w
        .add_plane(Vec3::zeros(), Vec3::new(0.0, 0.0, 1.0), m.steel)
        .unwrap();
    let mut sides = vec![];
    for k in 0..2 {
        for s in [-1.0, 1.0] {
            let mut p = Vec3::zeros();
            p[k] = s * half;
            sides.push(w.add_plane(p, -p, m.glass).unwrap());
        }
    }
    (floor, sides)
}

#[test]
fn wall_force_average_over_run_obeys_the_momentum_balance_and_a_resting_bed_weighs_its_mass() {
    let (mut w, m) = world(Vec3::new(-0.5, -0.5, -0.1), Vec3::new(0.5, 0.5, 1.5));
    let (floor, sides) = bin(&mut w, &m, 0.3);
    bed(&mut w, &m, 0.9, 11);
    let walls: Vec<WallId> = std::iter::once(floor).chain(sides.clone()).collect();
    assert!(w.wall_force_average(floor).is_err(), "not started yet");
    w.step(); // forces of a step exist: the balance below starts from them
    let mass = w.total_mass_kg();
    let dt = w.time_step_s();

    // 1. while the bed falls (large momentum changes), over one `run`
    for &id in &walls {
        w.start_wall_force_average(id).unwrap();
    }
    let ck = w.save_checkpoint().unwrap();
    let (p0, f0) = (momentum_z(&w), contact_force_z(&w));
    let n = 400u64;
    w.run(n);
    let (p1, f1) = (momentum_z(&w), contact_force_z(&w));
    // velocity Verlet: P_N − P_0 = Σ_k Δt (F_{k−1} + F_k)/2 + N Δt M g, so the wall impulse
    // Σ_k Δt W_k (W = −F) = N Δt M g − (P_N − P_0) − Δt (F_N − F_0)/2: exact up to rounding
    // of ~N × spheres terms (1e-16 each), hence 1e-9 of the weight impulse
    let expected = n as f64 * dt * mass * G_Z - (p1 - p0) - dt * (f1 - f0) / 2.0;
    let impulse: f64 = walls
        .iter()
        .map(|&id| w.wall_force_average(id).unwrap().impulse_n_s.z)
        .sum();
    let scale = n as f64 * dt * mass * G_Z.abs();
    assert!(
        (impulse - expected).abs() < 1e-9 * scale,
        "wall impulse {impulse} N s, momentum balance {expected} N s"
    );
    assert!(
        (p1 - p0).abs() > 0.1 * scale,
        "set-up: the bed must still be falling (a test of the balance, not of rest)"
    );
    let a = w.wall_force_average(floor).unwrap();
    assert_eq!(a.steps, n);
    assert!((a.duration_s - n as f64 * dt).abs() < 1e-12 * a.duration_s);
    // `run(n)` averages exactly what n single steps average
    let mut b = World::load_checkpoint(&ck).unwrap();
    for _ in 0..n {
        b.step();
    }
    assert_eq!(b.wall_force_average(floor).unwrap(), a);

    // 2. the bed at rest: its mean force on the floor is its weight; the only difference
    // allowed is the discretisation term of the balance above, |ΔP|/(NΔt) + |ΔF|/(2N)
    let n = 2000u64;
    w.run(8000);
    for &id in &walls {
        w.start_wall_force_average(id).unwrap();
    }
    let (p0, f0) = (momentum_z(&w), contact_force_z(&w));
    w.run(n);
    let (p1, f1) = (momentum_z(&w), contact_force_z(&w));
    let weight = mass * G_Z;
    let allowed = (p1 - p0).abs() / (n as f64 * dt) + (f1 - f0).abs() / (2.0 * n as f64);
    assert!(
        allowed < 0.01 * weight.abs(),
        "bed not at rest: {allowed} N"
    );
    let fz = w.wall_force_average(floor).unwrap().force_n.z;
    assert!(
        (fz - weight).abs() <= allowed + 1e-9 * weight.abs(),
        "mean floor force {fz} N, weight {weight} N, allowed {allowed} N"
    );
    // frictionless side walls carry no weight (normal forces are horizontal)
    for &s in &sides {
        assert!(w.wall_force_average(s).unwrap().force_n.z.abs() < 1e-12 * weight.abs());
    }
    w.stop_wall_force_average(floor).unwrap();
    assert!(w.wall_force_average(floor).is_err());
    assert!(w.start_wall_force_average(WallId(99)).is_err());
}

#[test]
fn flow_counters_count_the_mass_that_left_the_region_above_them() {
    let (mut w, m) = world(Vec3::new(-0.5, -0.5, -0.1), Vec3::new(0.5, 0.5, 2.0));
    bin(&mut w, &m, 0.3);
    fill(
        &mut w,
        Vec3::new(-0.29, -0.29, 0.6),
        Vec3::new(0.29, 0.29, 1.6),
        spheres(
            SizeDistribution::Uniform {
                min: 0.025,
                max: 0.035,
            },
            m.coal,
        ),
        300,
        5,
    );
    // a plane below the fill but within the settled bed (~0.15 m deep): some particles end
    // above it
    let z0 = 0.12;
    let plane = w
        .add_flow_counter(FlowSurface::Plane(Plane {
            point_m: Vec3::new(0.0, 0.0, z0),
            normal: nalgebra::Unit::new_normalize(Vec3::new(0.0, 0.0, -1.0)),
        }))
        .unwrap();
    // the same cross-section as one mesh (normal +z: downward is backward) and as two halves
    let full = w
        .add_flow_counter(FlowSurface::Mesh(
            TriMesh::rectangle_z(-0.3, 0.3, -0.3, 0.3, z0).unwrap(),
        ))
        .unwrap();
    let halves = [(-0.3, 0.0), (0.0, 0.3)].map(|(x0, x1)| {
        w.add_flow_counter(FlowSurface::Mesh(
            TriMesh::rectangle_z(x0, x1, -0.3, 0.3, z0).unwrap(),
        ))
        .unwrap()
    });
    let above = |w: &World| -> (i64, f64) {
        let idx: Vec<usize> = (0..w.sphere_count())
            .filter(|&i| w.positions()[i].z > z0)
            .collect();
        (idx.len() as i64, idx.iter().map(|&i| w.mass_of(i)).sum())
    };
    let (n0, m0) = above(&w);
    w.run(5000);
    let (n1, m1) = above(&w);
    let c = w.flow_count(plane).unwrap();
    // every centre path is a chain of straight steps; each change of side is one crossing,
    // so the net count is exact and the net mass equals the mass that left the half-space
    // above to rounding of a few hundred additions (1e-12 relative)
    assert!(
        n1 > 0 && n1 < n0,
        "set-up: the bed must end across the plane ({n1})"
    );
    assert_eq!(c.net_count(), n0 - n1);
    assert!(
        (c.net_mass_kg() - (m0 - m1)).abs() < 1e-12 * m0,
        "{} kg counted, {} kg left",
        c.net_mass_kg(),
        m0 - m1
    );
    // the walls keep every centre inside the rectangle: the mesh counts what the plane does
    let f = w.flow_count(full).unwrap();
    assert_eq!(
        (f.backward_count, f.forward_count),
        (c.forward_count, c.backward_count)
    );
    // two halves partition the cross-section (a path exactly through x = 0 has measure zero)
    let h: Vec<_> = halves.iter().map(|&id| w.flow_count(id).unwrap()).collect();
    assert_eq!(h[0].backward_count + h[1].backward_count, c.forward_count);
    assert_eq!(h[0].forward_count + h[1].forward_count, c.backward_count);
    assert!(h[0].backward_count > 0 && h[1].backward_count > 0);
    assert!(
        ((h[0].net_mass_kg() + h[1].net_mass_kg()) + c.net_mass_kg()).abs() < 1e-12 * m0,
        "halves and plane disagree in mass"
    );
    w.reset_flow_count(plane).unwrap();
    assert_eq!(w.flow_count(plane).unwrap(), dem::FlowCount::default());
    assert!(w.flow_count(dem::FlowCounterId(9)).is_err());
    assert!(
        w.add_flow_counter(FlowSurface::Mesh(TriMesh {
            vertices: vec![],
            triangles: vec![]
        }))
        .is_err()
    );
}

fn sphere_volume(r: f64) -> f64 {
    4.0 / 3.0 * PI * r.powi(3)
}

/// Solid fraction of a box counted from the spheres whose centre is in it.
fn solid_fraction(w: &World, lo: Vec3, hi: Vec3) -> f64 {
    let v: f64 = (0..w.sphere_count())
        .filter(|&i| (0..3).all(|k| w.positions()[i][k] >= lo[k] && w.positions()[i][k] <= hi[k]))
        .map(|i| sphere_volume(w.radii()[i]))
        .sum();
    v / (hi - lo).product()
}

#[test]
fn pack_fill_reaches_the_target_volume_fraction() {
    let (mut w, m) = world(Vec3::new(-1.0, -1.0, -1.0), Vec3::new(1.0, 1.0, 1.0));
    let (lo, hi) = (Vec3::new(-0.2, -0.2, 0.0), Vec3::new(0.2, 0.2, 0.4));
    let vol = (hi - lo).product();
    let spec = |phi: f64, d: SizeDistribution, seed: u64| PackSpec {
        region: Region::Box { min: lo, max: hi },
        particle: spheres(d, m.coal),
        volume_fraction: phi,
        velocity_m_s: Vec3::zeros(),
        seed,
        max_attempts: 0,
    };
    // the fill stops when one more particle would overshoot by more than it would leave
    // missing: |φ − target| ≤ (largest particle volume / 2) / region volume
    let r1 = w
        .fill_pack(&spec(0.25, SizeDistribution::Constant(0.02), 1))
        .unwrap();
    let phi1 = solid_fraction(&w, lo, hi);
    assert!(r1.target_reached);
    assert!(
        (phi1 - 0.25).abs() <= 0.5 * sphere_volume(0.02) / vol,
        "φ = {phi1}"
    );
    assert!((r1.volume_fraction - phi1).abs() < 1e-12);
    assert_eq!(r1.inserted, w.sphere_count());
    // a second fill counts the particles already there (polydisperse: the largest size)
    let r2 = w
        .fill_pack(&spec(
            0.3,
            SizeDistribution::Uniform {
                min: 0.015,
                max: 0.025,
            },
            2,
        ))
        .unwrap();
    let phi2 = solid_fraction(&w, lo, hi);
    assert!(r2.target_reached, "{r2:?}");
    assert!(
        (phi2 - 0.3).abs() <= 0.5 * sphere_volume(0.025) / vol,
        "φ = {phi2}"
    );
    assert!(r2.inserted > 0 && r2.inserted < r1.inserted, "{r2:?}");
    // whole particles inside the region, no overlaps
    let (x, r) = (w.positions(), w.radii());
    for i in 0..x.len() {
        for k in 0..3 {
            assert!(x[i][k] - r[i] >= lo[k] - 1e-12 && x[i][k] + r[i] <= hi[k] + 1e-12);
        }
        for j in i + 1..x.len() {
            assert!(
                (x[i] - x[j]).norm() >= r[i] + r[j] - 1e-12,
                "overlap {i} {j}"
            );
        }
    }
    // a region already above the target gets nothing
    let r0 = w
        .fill_pack(&spec(0.1, SizeDistribution::Constant(0.02), 5))
        .unwrap();
    assert_eq!(r0.inserted, 0);
    assert!(r0.target_reached && (r0.volume_fraction - phi2).abs() < 1e-12);
    // beyond random close packing: ends at the attempt budget, reports it, no panic
    let mut s = spec(0.6, SizeDistribution::Constant(0.02), 3);
    s.max_attempts = 20_000;
    let r3 = w.fill_pack(&s).unwrap();
    assert!(!r3.target_reached);
    assert!(r3.volume_fraction < 0.6 && r3.volume_fraction >= phi2);
    for bad in [0.0, 1.0, -0.1, f64::NAN] {
        assert!(
            w.fill_pack(&spec(bad, SizeDistribution::Constant(0.02), 4))
                .is_err()
        );
    }
}

#[test]
fn reset_wall_history_restarts_the_tangential_spring_from_zero() {
    let (mut w, m) = world(Vec3::new(-1.0, -1.0, -0.5), Vec3::new(1.0, 1.0, 1.0));
    let floor = w
        .add_plane(Vec3::zeros(), Vec3::new(0.0, 0.0, 1.0), m.steel)
        .unwrap();
    let r = 0.04;
    let id = w
        .add_sphere(
            Vec3::new(0.0, 0.0, r),
            Vec3::zeros(),
            Vec3::zeros(),
            r,
            m.coal,
        )
        .unwrap();
    w.run(2000); // settled on the floor
    // slide it: the floor's tangential spring loads
    w.set_velocity(id, Vec3::new(0.1, 0.0, 0.0), Vec3::zeros())
        .unwrap();
    w.step();
    w.step();
    assert!(w.energy().elastic_tangential_j > 0.0);
    let mut unreset = World::load_checkpoint(&w.save_checkpoint().unwrap()).unwrap();
    w.reset_wall_contact_history(floor).unwrap();
    assert_eq!(w.energy().elastic_tangential_j, 0.0);
    // the next step, from the textbook velocity Verlet and Mindlin spring: half kick with
    // the stored forces, drift, then a spring of one step's tangential slip ξ = v_t Δt at
    // the contact point, energy ½ St |ξ|² with St = 8 G* √(R δ)
    let (x, v, om) = (
        w.positions()[0],
        w.velocities()[0],
        w.angular_velocities()[0],
    );
    let (f, t) = (w.forces()[0], w.torques()[0]);
    let mass = RHO * sphere_volume(r);
    let inertia = 0.4 * mass * r * r;
    let dt = w.time_step_s();
    let h = 0.5 * dt;
    let vh = v + (f / mass + Vec3::new(0.0, 0.0, G_Z)) * h;
    let wh = om + t / inertia * h;
    let z1 = x.z + vh.z * dt;
    let delta = r - z1;
    let n = Vec3::new(0.0, 0.0, 1.0);
    let vt = vh - n * n.dot(&vh) - (wh * r).cross(&n);
    let xi = vt * dt;
    let (c, s) = (coal(), Material::steel());
    let g_star = 1.0
        / ((2.0 - c.poisson_ratio) / c.shear_modulus_pa
            + (2.0 - s.poisson_ratio) / s.shear_modulus_pa);
    let st = 8.0 * g_star * (r * delta).sqrt();
    let e_theory = 0.5 * st * xi.norm_squared();
    // the spring is below the Coulomb limit μ Fn (Fn ≈ Hertz 4/3 E* √R δ^1.5), so untruncated
    let e_star = 1.0
        / ((1.0 - c.poisson_ratio.powi(2)) / c.youngs_modulus_pa()
            + (1.0 - s.poisson_ratio.powi(2)) / s.youngs_modulus_pa());
    let fn_hertz = 4.0 / 3.0 * e_star * r.sqrt() * delta.powf(1.5);
    assert!(
        st * xi.norm() < 0.8 * 0.5 * fn_hertz,
        "set-up: spring would slide"
    );
    w.step();
    unreset.step();
    // same arithmetic up to the order of a few roundings (relative 1e-16 each; δ is a
    // difference of two ~R values, 1e-14): 1e-9
    let e = w.energy().elastic_tangential_j;
    assert!(
        (e - e_theory).abs() < 1e-9 * e_theory,
        "spring energy {e} J, one fresh step {e_theory} J"
    );
    // without the reset the old spring goes on: clearly not one step's
    let e_old = unreset.energy().elastic_tangential_j;
    assert!(e_old > 1.5 * e_theory, "{e_old} vs {e_theory}");
    assert!(w.reset_wall_contact_history(WallId(7)).is_err());
    w.reset_all_wall_contact_histories();
    assert_eq!(w.energy().elastic_tangential_j, 0.0);
}

#[test]
fn wall_names_averages_and_counters_survive_a_checkpoint_restart() {
    let (mut a, m) = world(Vec3::new(-0.5, -0.5, -0.1), Vec3::new(0.5, 0.5, 1.5));
    let (floor, sides) = bin(&mut a, &m, 0.3);
    let belt = a
        .add_mesh(
            TriMesh::rectangle_z(-0.3, 0.3, -0.3, 0.3, 0.002).unwrap(),
            m.steel,
        )
        .unwrap();
    a.set_conveyor_velocity(belt, Vec3::new(0.2, 0.0, 0.0))
        .unwrap();
    a.set_wall_name(floor, "floor").unwrap();
    a.set_wall_name(belt, "belt").unwrap();
    a.set_wall_name(sides[2], "front").unwrap();
    bed(&mut a, &m, 0.8, 3);
    let counter = a
        .add_flow_counter(FlowSurface::Plane(Plane {
            point_m: Vec3::new(0.0, 0.0, 0.2),
            normal: nalgebra::Unit::new_normalize(Vec3::new(0.0, 0.0, -1.0)),
        }))
        .unwrap();
    a.run(300);
    a.start_wall_force_average(belt).unwrap();
    a.run(200);
    let ck = a.save_checkpoint().unwrap();
    a.run(700);
    // a fresh process knows the walls by name only
    let mut b = World::load_checkpoint(&ck).unwrap();
    let (bf, bb, bs) = (
        b.wall_id("floor").unwrap(),
        b.wall_id("belt").unwrap(),
        b.wall_id("front").unwrap(),
    );
    assert_eq!((bf, bb, bs), (floor, belt, sides[2]));
    assert_eq!(b.wall_shape(bb).unwrap(), a.wall_shape(belt).unwrap());
    assert_eq!(b.wall_name(sides[0]).unwrap(), None);
    assert_eq!(b.wall_name(bb).unwrap(), Some("belt"));
    b.run(700);
    assert_eq!(fingerprint(&a), fingerprint(&b));
    assert!(a.flow_count(counter).unwrap().forward_count > 0);
    assert_eq!(
        a.flow_count(counter).unwrap(),
        b.flow_count(counter).unwrap()
    );
    assert_eq!(
        a.wall_force_average(belt).unwrap(),
        b.wall_force_average(bb).unwrap()
    );
    assert_eq!(a.wall_force_average(belt).unwrap().steps, 900);
    for (x, y) in [(floor, bf), (belt, bb)] {
        let (fa, fb) = (a.wall_force(x).unwrap(), b.wall_force(y).unwrap());
        assert_eq!(fa.map(f64::to_bits), fb.map(f64::to_bits));
    }
    // a version-3 checkpoint (the same main block, no extension) still loads, unnamed
    let mut v3 = ck.clone();
    v3[..8].copy_from_slice(b"DEMCKPT3");
    let c = World::load_checkpoint(&v3).unwrap();
    assert!(c.wall_id("floor").is_err());
    assert_eq!(c.wall_count(), a.wall_count());
    // names: unique, non-empty, of existing walls; lookups of unknown names fail
    assert!(matches!(
        b.wall_id("chute"),
        Err(dem::Error::UnknownWallName(_))
    ));
    assert!(b.set_wall_name(bs, "floor").is_err());
    assert!(b.set_wall_name(bs, "").is_err());
    assert!(b.set_wall_name(WallId(42), "x").is_err());
    b.set_wall_name(bf, "floor").unwrap(); // the same name again is fine
    b.set_wall_name(bf, "base").unwrap();
    assert_eq!(b.wall_id("base").unwrap(), floor);
    assert!(b.wall_id("floor").is_err());
}
