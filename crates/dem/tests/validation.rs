//! Physics validation of the DEM engine against closed-form results.
//! Every expected value is computed here from theory, never copied from the engine.

mod common;
use common::{fingerprint, liggghts};
use dem::{
    ClumpTemplate, ContactModel, Interaction, Material, MaterialId, MaterialTable, TriMesh, Vec3,
    World, WorldConfig, hertz_contact_time_s,
};

const R: f64 = 0.04;
const RHO: f64 = 1357.0;

struct Setup {
    world: World,
    coal: MaterialId,
    steel: MaterialId,
}

/// Coal-like particles of shear modulus `g`, steel walls; every pair with restitution `e`,
/// friction `mu_s`, rolling friction `mu_r`.
fn setup(g: f64, e: f64, mu_s: f64, mu_r: f64, dt_fraction: f64, gravity: bool) -> Setup {
    let mut t = MaterialTable::new();
    let coal = t.add_material(Material::new("coal", 0.2, g, RHO)).unwrap();
    let steel = t.add_material(Material::steel()).unwrap();
    for (a, b) in [(coal, coal), (coal, steel), (steel, steel)] {
        t.set_interaction(a, b, Interaction::new(e, mu_s, mu_r))
            .unwrap();
    }
    let tr = Material::new("coal", 0.2, g, RHO).rayleigh_time_s(R);
    let mut cfg = WorldConfig::new(
        Vec3::new(-2.0, -2.0, -1.0),
        Vec3::new(2.0, 2.0, 3.0),
        dt_fraction * tr,
    );
    if !gravity {
        cfg.gravity_m_s2 = Vec3::zeros();
    }
    Setup {
        world: World::new(cfg, t).unwrap(),
        coal,
        steel,
    }
}

fn mass(r: f64) -> f64 {
    RHO * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3)
}

fn e_star(g: f64, nu: f64) -> f64 {
    let e = 2.0 * g * (1.0 + nu);
    e / (2.0 * (1.0 - nu * nu))
}

fn e_star_wall(g: f64) -> f64 {
    let e1 = 2.0 * g * 1.2;
    let s = Material::steel();
    1.0 / ((1.0 - 0.04) / e1 + (1.0 - 0.09) / s.youngs_modulus_pa())
}

/// Head-on impacts: returns (e_eff, contact duration) for sphere-sphere or sphere-plane.
fn impact(g: f64, e: f64, v0: f64, wall: bool, dt_fraction: f64) -> (f64, f64) {
    let mut s = setup(g, e, 0.5, 0.3, dt_fraction, false);
    let w = &mut s.world;
    let gap = 0.2 * v0 * w.time_step_s() * 10.0;
    let (a, b) = if wall {
        w.add_plane(Vec3::zeros(), Vec3::z(), s.steel).unwrap();
        let a = w
            .add_sphere(
                Vec3::new(0.0, 0.0, R + gap),
                Vec3::new(0.0, 0.0, -v0),
                Vec3::zeros(),
                R,
                s.coal,
            )
            .unwrap();
        (a, None)
    } else {
        let a = w
            .add_sphere(
                Vec3::new(-R - gap, 0.0, 1.0),
                Vec3::new(v0, 0.0, 0.0),
                Vec3::zeros(),
                R,
                s.coal,
            )
            .unwrap();
        let b = w
            .add_sphere(
                Vec3::new(R + gap, 0.0, 1.0),
                Vec3::new(-v0, 0.0, 0.0),
                Vec3::zeros(),
                R,
                s.coal,
            )
            .unwrap();
        (a, Some(b))
    };
    let dt = w.time_step_s();
    let mut touching_steps = 0u64;
    let mut was = false;
    let mut done = false;
    for _ in 0..2_000_000 {
        w.step();
        let ia = w.index_of(a).unwrap();
        let t = w.forces()[ia] != Vec3::zeros();
        if t {
            touching_steps += 1;
        }
        if was && !t {
            done = true;
            break;
        }
        was = t;
    }
    assert!(done, "contact never ended");
    let ia = w.index_of(a).unwrap();
    let e_eff = match b {
        None => w.velocities()[ia].z / v0,
        Some(b) => {
            let ib = w.index_of(b).unwrap();
            (w.velocities()[ib].x - w.velocities()[ia].x) / (2.0 * v0)
        }
    };
    (e_eff, touching_steps as f64 * dt)
}

#[test]
fn restitution_sphere_sphere_and_plane_within_2_percent() {
    for g in [1e6, 2e9] {
        for e in [0.25, 0.6] {
            for wall in [false, true] {
                let (e_eff, _) = impact(g, e, 2.0, wall, 0.01);
                let err = (e_eff - e) / e;
                assert!(
                    err.abs() < 0.02,
                    "G {g} e {e} wall {wall}: e_eff {e_eff} ({:.2} %)",
                    100.0 * err
                );
            }
        }
    }
}

#[test]
fn contact_duration_matches_hertz_within_3_percent() {
    for g in [1e6, 2e9] {
        // sphere-sphere: m* = m/2, R* = R/2, approach speed 2 v0
        let v0 = 1.0;
        let (e_eff, t) = impact(g, 1.0, v0, false, 0.005);
        assert!((e_eff - 1.0).abs() < 1e-3, "elastic impact e {e_eff}");
        let th = hertz_contact_time_s(mass(R) / 2.0, R / 2.0, e_star(g, 0.2), 2.0 * v0);
        assert!(
            ((t - th) / th).abs() < 0.03,
            "G {g} pp: t {t} vs Hertz {th}"
        );
        // sphere-plane: m* = m, R* = R
        let (_, t) = impact(g, 1.0, v0, true, 0.005);
        let th = hertz_contact_time_s(mass(R), R, e_star_wall(g), v0);
        assert!(
            ((t - th) / th).abs() < 0.03,
            "G {g} wall: t {t} vs Hertz {th}"
        );
    }
}

#[test]
fn energy_is_conserved_for_elastic_frictionless_contacts() {
    // 27 spheres bouncing in a closed box under gravity, e = 1, mu = 0, 1e5 steps.
    let mut s = setup(1e6, 1.0, 0.0, 0.0, 0.02, true);
    let w = &mut s.world;
    w.add_box_planes(
        Vec3::new(-0.5, -0.5, 0.0),
        Vec3::new(0.5, 0.5, 1.0),
        s.steel,
        true,
    )
    .unwrap();
    let mut k = 0;
    for i in 0..3 {
        for j in 0..3 {
            for l in 0..3 {
                k += 1;
                let x = Vec3::new(
                    -0.3 + 0.3 * i as f64,
                    -0.3 + 0.3 * j as f64,
                    0.2 + 0.3 * l as f64,
                );
                let v = Vec3::new(
                    (k as f64 * 0.37).sin(),
                    (k as f64 * 0.71).cos(),
                    (k as f64 * 1.3).sin(),
                );
                w.add_sphere(x, v, Vec3::zeros(), R, s.coal).unwrap();
            }
        }
    }
    w.step();
    let e0 = w.energy().total_j();
    let mut worst: f64 = 0.0;
    for n in 0..100_000 {
        w.step();
        if n % 1000 == 0 {
            worst = worst.max(((w.energy().total_j() - e0) / e0).abs());
        }
    }
    let e1 = w.energy().total_j();
    worst = worst.max(((e1 - e0) / e0).abs());
    assert!(w.contact_stats().rebuilds > 10);
    assert!(worst < 1e-3, "relative energy error {worst:e}");
}

/// Sphere on an incline of angle theta: returns (acceleration along slope, slip ratio
/// (v - omega R)/v at the end).
fn incline(theta: f64, mu_s: f64, mu_r: f64, v0: f64, time: f64) -> (f64, f64, f64) {
    let mut s = setup(1e6, 0.25, mu_s, mu_r, 0.05, true);
    let w = &mut s.world;
    // gravity tilted instead of the plane: plane z = 0, slope direction +x
    let g = 9.81;
    w.set_gravity(Vec3::new(g * theta.sin(), 0.0, -g * theta.cos()));
    w.add_plane(Vec3::zeros(), Vec3::z(), s.steel).unwrap();
    // start at the static Hertz overlap to avoid a bounce
    let fn_ = mass(R) * g * theta.cos();
    let delta = (fn_ / (4.0 / 3.0 * e_star_wall(1e6) * R.sqrt())).powf(2.0 / 3.0);
    let id = w
        .add_sphere(
            Vec3::new(0.0, 0.0, R - delta),
            Vec3::new(v0, 0.0, 0.0),
            Vec3::new(0.0, v0 / R, 0.0),
            R,
            s.coal,
        )
        .unwrap();
    let dt = w.time_step_s();
    let settle = (0.2 / dt) as u64;
    w.run(settle);
    let i = w.index_of(id).unwrap();
    let v1 = w.velocities()[i].x;
    let n = (time / dt) as u64;
    w.run(n);
    let i = w.index_of(id).unwrap();
    let v2 = w.velocities()[i].x;
    let omega = w.angular_velocities()[i].y;
    let a = (v2 - v1) / (n as f64 * dt);
    let slip = if v2.abs() > 1e-9 {
        (v2 - omega * R) / v2
    } else {
        0.0
    };
    (a, slip, v2)
}

#[test]
fn incline_rolls_below_and_slides_above_tan_theta_3_5_mu() {
    let mu = 0.2; // critical tan(theta) = 3.5 mu = 0.7 (35 deg)
    let g = 9.81;
    // rolls without slip: a = 5/7 g sin(theta)
    let th = 30f64.to_radians();
    let (a, slip, _) = incline(th, mu, 0.0, 0.0, 0.5);
    let a_th = 5.0 / 7.0 * g * th.sin();
    assert!(((a - a_th) / a_th).abs() < 0.02, "rolling a {a} vs {a_th}");
    assert!(slip.abs() < 0.01, "rolling slip {slip}");
    // slides: a = g (sin - mu cos)
    let th = 40f64.to_radians();
    let (a, slip, _) = incline(th, mu, 0.0, 0.0, 0.5);
    let a_th = g * (th.sin() - mu * th.cos());
    assert!(((a - a_th) / a_th).abs() < 0.02, "sliding a {a} vs {a_th}");
    assert!(slip > 0.05, "sliding sphere should slip, slip {slip}");
}

#[test]
fn rolling_friction_stops_a_rolling_sphere_below_tan_theta_mu_r() {
    let mu_r = 0.1;
    let g = 9.81;
    // tan(theta) = 0.05 < mu_r: a rolling sphere decelerates at 5/7 g (sin - mu_r cos), stops,
    // and stays at rest
    let th = 0.05f64.atan();
    let (_, _, v_end) = incline(th, 0.8, mu_r, 0.3, 1.5);
    assert!(v_end.abs() < 1e-3, "sphere still moving: v {v_end}");
    // above: accelerates at 5/7 g (sin - mu_r cos)
    let th = 0.2f64.atan();
    let (a, _, _) = incline(th, 0.8, mu_r, 0.0, 0.5);
    let a_th = 5.0 / 7.0 * g * (th.sin() - mu_r * th.cos());
    assert!(((a - a_th) / a_th).abs() < 0.03, "a {a} vs {a_th}");
}

#[test]
fn resting_sphere_with_rolling_friction_does_not_jitter() {
    let mut s = setup(1e6, 0.25, 0.5, 0.3, 0.15, true);
    let w = &mut s.world;
    w.add_plane(Vec3::zeros(), Vec3::z(), s.steel).unwrap();
    let id = w
        .add_sphere(
            Vec3::new(0.0, 0.0, R),
            Vec3::zeros(),
            Vec3::new(0.0, 0.5, 0.0),
            R,
            s.coal,
        )
        .unwrap();
    w.run(4000);
    let i = w.index_of(id).unwrap();
    assert!(
        w.angular_velocities()[i].norm() < 1e-6,
        "omega {}",
        w.angular_velocities()[i]
    );
    assert!(w.velocities()[i].norm() < 1e-6, "v {}", w.velocities()[i]);
}

/// Exact inertia of two equal overlapping spheres on the z axis (a solid of revolution):
/// volume, I_zz and I_xx about the centre by 1-D integration of disks.
fn dumbbell_exact(r: f64, d: f64) -> (f64, f64, f64) {
    let n = 200_000;
    let (z0, z1) = (-d / 2.0 - r, d / 2.0 + r);
    let h = (z1 - z0) / n as f64;
    let (mut v, mut izz, mut ixx) = (0.0, 0.0, 0.0);
    for k in 0..n {
        let z = z0 + (k as f64 + 0.5) * h;
        let a = (r * r - (z - d / 2.0).powi(2)).max(0.0);
        let b = (r * r - (z + d / 2.0).powi(2)).max(0.0);
        let rho2 = a.max(b);
        let area = std::f64::consts::PI * rho2;
        v += area * h;
        izz += 0.5 * area * rho2 * h;
        ixx += area * (rho2 / 4.0 + z * z) * h;
    }
    (v, izz, ixx)
}

#[test]
fn clump_inertia_matches_analytic_composite() {
    let r = 0.03;
    let d = 0.03; // strong overlap
    let t = ClumpTemplate::new(
        &[Vec3::new(0.0, 0.0, -d / 2.0), Vec3::new(0.0, 0.0, d / 2.0)],
        &[r, r],
    )
    .unwrap();
    let (v, izz, ixx) = dumbbell_exact(r, d);
    assert!(
        ((t.volume_m3 - v) / v).abs() < 0.003,
        "volume {} vs {v}",
        t.volume_m3
    );
    let mut i = t.inertia_per_density_m5.as_slice().to_vec();
    i.sort_by(f64::total_cmp);
    assert!(
        ((i[0] - izz) / izz).abs() < 0.005,
        "I_axis {} vs {izz}",
        i[0]
    );
    assert!(
        ((i[1] - ixx) / ixx).abs() < 0.005,
        "I_perp {} vs {ixx}",
        i[1]
    );
    assert!(
        ((i[2] - ixx) / ixx).abs() < 0.005,
        "I_perp {} vs {ixx}",
        i[2]
    );
    // The COM is at the midpoint, offsets symmetric
    assert!(t.com_input_m.norm() < 1e-4 * r);
}

#[test]
fn clump_falls_and_rests_on_floor_without_penetration() {
    let mut s = setup(1e6, 0.25, 0.5, 0.1, 0.1, true);
    let w = &mut s.world;
    w.add_plane(Vec3::zeros(), Vec3::z(), s.steel).unwrap();
    let t = ClumpTemplate::new(
        &[
            Vec3::new(-0.03, 0.0, 0.0),
            Vec3::new(0.03, 0.0, 0.0),
            Vec3::new(0.0, 0.03, 0.0),
        ],
        &[0.03, 0.03, 0.025],
    )
    .unwrap();
    let tid = w.add_clump_template(t.clone());
    let q = nalgebra::UnitQuaternion::from_euler_angles(0.3, 0.2, 0.1);
    let b = w
        .add_clump(
            tid,
            1.0,
            Vec3::new(0.0, 0.0, 0.2),
            q,
            Vec3::zeros(),
            Vec3::new(1.0, 0.0, 0.0),
            s.coal,
        )
        .unwrap();
    w.run(8000);
    let (x, v, _, omega, m, _) = w.body_state(b).unwrap();
    assert!(
        v.norm() < 1e-3 && omega.norm() < 1e-2,
        "still moving v {v} w {omega}"
    );
    assert!((m - t.mass_kg(RHO)).abs() < 1e-12);
    // every member sphere above the floor within a small Hertz overlap (< 5 % of r)
    for i in 0..w.sphere_count() {
        let z = w.positions()[i].z - w.radii()[i];
        assert!(z > -0.05 * w.radii()[i], "member penetrates: {z}");
    }
    assert!(x.z > 0.0);
}

/// Force from a resting sphere at overlap `delta` on a plane versus on a 2-triangle mesh
/// (sphere above the shared diagonal edge) and a 4-triangle fan (above the shared vertex).
#[test]
fn mesh_edge_and_vertex_contacts_equal_plane_contact() {
    let delta = 1e-3;
    let force_on = |mesh: Option<TriMesh>, at: Vec3| {
        let mut s = setup(1e6, 1.0, 0.0, 0.0, 0.01, false);
        let w = &mut s.world;
        let wall = match mesh {
            None => w.add_plane(Vec3::zeros(), Vec3::z(), s.steel).unwrap(),
            Some(m) => w.add_mesh(m, s.steel).unwrap(),
        };
        w.add_sphere(
            Vec3::new(at.x, at.y, R - delta),
            Vec3::zeros(),
            Vec3::zeros(),
            R,
            s.coal,
        )
        .unwrap();
        w.step();
        (
            w.wall_force(wall).unwrap(),
            w.contact_stats().wall_contacts,
            R - w.positions()[0].z,
        )
    };
    let (fp, np, d1) = force_on(None, Vec3::new(0.3, 0.3, 0.0));
    assert_eq!(np, 1);
    // analytic Hertz force at the overlap after the step (elastic, frictionless)
    let f_th = 4.0 / 3.0 * e_star_wall(1e6) * R.sqrt() * d1.powf(1.5);
    assert!(
        ((-fp.z - f_th) / f_th).abs() < 1e-6,
        "plane force {} vs {f_th}",
        -fp.z
    );
    let square = TriMesh::rectangle_z(0.0, 1.0, 0.0, 1.0, 0.0).unwrap(); // diagonal (0,0)-(1,1)
    for at in [
        Vec3::new(0.5, 0.5, 0.0),
        Vec3::new(0.3, 0.3, 0.0),
        Vec3::new(0.5, 0.49, 0.0),
        Vec3::new(0.0, 0.0, 0.0),
    ] {
        let (fm, nm, _) = force_on(Some(square.clone()), at);
        assert_eq!(nm, 1, "double counted at {at}");
        assert!(
            (fm - fp).norm() < 1e-9 * fp.norm(),
            "mesh {fm} vs plane {fp} at {at}"
        );
    }
    // 4-triangle fan around a central vertex
    let c = Vec3::new(0.5, 0.5, 0.0);
    let corners = [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
    ];
    let mut soup = vec![];
    for k in 0..4 {
        soup.push([c, corners[k], corners[(k + 1) % 4]]);
    }
    let fan = TriMesh::from_triangle_soup(&soup).unwrap();
    for at in [c, Vec3::new(0.5, 0.3, 0.0)] {
        let (fm, nm, _) = force_on(Some(fan.clone()), at);
        assert_eq!(nm, 1, "double counted at {at}");
        assert!(
            (fm - fp).norm() < 1e-9 * fp.norm(),
            "fan {fm} vs plane {fp}"
        );
    }
}

#[test]
fn convex_mesh_edge_contact_equals_plane_at_same_distance() {
    // A sphere touching the ridge of a roof (two faces at 90 degrees) from above at 45 deg
    // touches only the edge; its force equals a plane contact with the same overlap.
    let delta = 1e-3;
    let mut s = setup(1e6, 1.0, 0.0, 0.0, 0.01, false);
    let w = &mut s.world;
    let roof = TriMesh::from_triangle_soup(&[
        [
            Vec3::new(-1.0, -0.5, -1.0),
            Vec3::new(-1.0, 0.5, -1.0),
            Vec3::new(0.0, 0.5, 0.0),
        ],
        [
            Vec3::new(-1.0, -0.5, -1.0),
            Vec3::new(0.0, 0.5, 0.0),
            Vec3::new(0.0, -0.5, 0.0),
        ],
        [
            Vec3::new(0.0, -0.5, 0.0),
            Vec3::new(0.0, 0.5, 0.0),
            Vec3::new(1.0, 0.5, -1.0),
        ],
        [
            Vec3::new(0.0, -0.5, 0.0),
            Vec3::new(1.0, 0.5, -1.0),
            Vec3::new(1.0, -0.5, -1.0),
        ],
    ])
    .unwrap();
    let wall = w.add_mesh(roof, s.steel).unwrap();
    // straight above the ridge: closest features are the ridge edge on both faces
    w.add_sphere(
        Vec3::new(0.0, 0.0, R - delta),
        Vec3::zeros(),
        Vec3::zeros(),
        R,
        s.coal,
    )
    .unwrap();
    w.step();
    let f = w.wall_force(wall).unwrap();
    assert_eq!(w.contact_stats().wall_contacts, 1);
    let d1 = R - w.positions()[0].z;
    let f_th = 4.0 / 3.0 * e_star_wall(1e6) * R.sqrt() * d1.powf(1.5);
    assert!(
        ((f.norm() - f_th) / f_th).abs() < 1e-6,
        "edge force {} vs {f_th}",
        f.norm()
    );
    assert!(f.x.abs() < 1e-9 * f_th && f.z < 0.0);
}

#[test]
fn conveyor_drags_a_sphere_to_two_sevenths_of_belt_speed() {
    // Sphere at rest on a belt moving at vb: angular momentum about the contact point is
    // conserved, so it ends rolling at v = 2/7 vb (rolling friction off).
    let mut s = setup(1e6, 0.25, 0.5, 0.0, 0.05, true);
    let w = &mut s.world;
    let belt = w
        .add_mesh(
            TriMesh::rectangle_z(-1.5, 1.5, -0.5, 0.5, 0.0).unwrap(),
            s.steel,
        )
        .unwrap();
    let vb = 0.7;
    w.set_conveyor_velocity(belt, Vec3::new(vb, 0.0, 0.0))
        .unwrap();
    let fn_ = mass(R) * 9.81;
    let delta = (fn_ / (4.0 / 3.0 * e_star_wall(1e6) * R.sqrt())).powf(2.0 / 3.0);
    let id = w
        .add_sphere(
            Vec3::new(-1.0, 0.0, R - delta),
            Vec3::zeros(),
            Vec3::zeros(),
            R,
            s.coal,
        )
        .unwrap();
    let mut impulse_x = 0.0;
    let dt = w.time_step_s();
    for _ in 0..(0.3 / dt) as u64 {
        w.step();
        impulse_x += w.mesh_force(belt).unwrap().x * dt;
    }
    let i = w.index_of(id).unwrap();
    let v = w.velocities()[i].x;
    assert!(
        ((v - 2.0 / 7.0 * vb) / (2.0 / 7.0 * vb)).abs() < 0.02,
        "v {v}"
    );
    // belt shear impulse = −(momentum gained by the sphere)
    assert!(
        ((impulse_x + mass(R) * v) / (mass(R) * v)).abs() < 0.02,
        "impulse {impulse_x}"
    );
}

#[test]
fn time_step_warning_for_stiff_material() {
    let mut s = setup(2e9, 0.25, 0.5, 0.3, 0.15, true);
    s.world
        .add_sphere(
            Vec3::new(0.0, 0.0, 0.5),
            Vec3::zeros(),
            Vec3::zeros(),
            R,
            s.coal,
        )
        .unwrap();
    assert!(s.world.check_time_step().is_empty());
    let tr = s.world.rayleigh_time_s().unwrap();
    let warn = s.world.set_time_step_s(0.5 * tr).unwrap();
    assert!(
        matches!(warn[0], dem::TimeStepWarning::RayleighFraction { fraction, .. } if (fraction - 0.5).abs() < 1e-9)
    );
    assert!(s.world.set_time_step_s(0.19 * tr).unwrap().is_empty());
    // a particle at 5 km/s: its Hertz contact time (~8.7e-5 s) is < 5 dt, and it crosses
    // the skin in one step
    s.world
        .set_velocity(0, Vec3::new(0.0, 0.0, -5000.0), Vec3::zeros())
        .unwrap();
    let warn = s.world.check_time_step();
    assert!(
        warn.iter()
            .any(|w| matches!(w, dem::TimeStepWarning::HertzTime { .. })),
        "{warn:?}"
    );
    assert!(
        warn.iter()
            .any(|w| matches!(w, dem::TimeStepWarning::SkinTravel { .. })),
        "{warn:?}"
    );
}

fn bed_world(threads: usize) -> World {
    let mut s = setup(1e6, 0.25, 0.5, 0.3, 0.15, true);
    let w = &mut s.world;
    w.set_num_threads(threads).unwrap();
    w.add_box_planes(
        Vec3::new(-0.6, -0.6, 0.0),
        Vec3::new(0.6, 0.6, 2.0),
        s.steel,
        false,
    )
    .unwrap();
    let belt = w
        .add_mesh(
            TriMesh::rectangle_z(-0.6, 0.6, -0.6, 0.6, 0.001).unwrap(),
            s.steel,
        )
        .unwrap();
    w.set_conveyor_velocity(belt, Vec3::new(0.3, 0.0, 0.0))
        .unwrap();
    let t = ClumpTemplate::new(
        &[Vec3::new(-0.02, 0.0, 0.0), Vec3::new(0.02, 0.0, 0.0)],
        &[0.03, 0.03],
    )
    .unwrap();
    let tid = w.add_clump_template(t);
    w.fill(&dem::FillSpec {
        region: dem::Region::Box {
            min: Vec3::new(-0.55, -0.55, 0.05),
            max: Vec3::new(0.55, 0.55, 0.8),
        },
        particle: dem::ParticleSpec {
            shape: dem::Shape::Sphere(dem::SizeDistribution::Uniform {
                min: 0.03,
                max: 0.045,
            }),
            material: s.coal,
        },
        count: 500,
        velocity_m_s: Vec3::zeros(),
        seed: 7,
        attempts_per_particle: 200,
    })
    .unwrap();
    w.fill(&dem::FillSpec {
        region: dem::Region::Box {
            min: Vec3::new(-0.55, -0.55, 0.85),
            max: Vec3::new(0.55, 0.55, 1.3),
        },
        particle: dem::ParticleSpec {
            shape: dem::Shape::Clump {
                template: tid,
                scale: dem::SizeDistribution::Constant(1.0),
            },
            material: s.coal,
        },
        count: 100,
        velocity_m_s: Vec3::zeros(),
        seed: 8,
        attempts_per_particle: 200,
    })
    .unwrap();
    s.world
}

#[test]
fn bit_identical_for_one_two_and_three_threads() {
    let mut a = bed_world(1);
    let mut b = bed_world(2);
    // three threads on two cores: uneven ranges, one thread waiting on another
    let mut c = bed_world(3);
    a.run(1500);
    b.run(1500);
    c.run(1500);
    assert_eq!(fingerprint(&a), fingerprint(&c));
    assert!(
        a.contact_stats().pair_contacts > 300,
        "{:?}",
        a.contact_stats()
    );
    assert_eq!(fingerprint(&a), fingerprint(&b));
    assert_eq!(
        a.wall_force(dem::WallId(5)).unwrap().x.to_bits(),
        b.wall_force(dem::WallId(5)).unwrap().x.to_bits()
    );
}

#[test]
fn run_equals_repeated_single_steps() {
    // `run` lets one step's gather do the next step's drift; `step` never does
    let mut a = bed_world(2);
    let mut b = bed_world(1);
    a.run(600);
    for _ in 0..600 {
        b.step();
    }
    assert_eq!(fingerprint(&a), fingerprint(&b));
    assert_eq!(a.contact_stats(), b.contact_stats());
    assert_eq!(
        a.wall_force(dem::WallId(5)).unwrap().x.to_bits(),
        b.wall_force(dem::WallId(5)).unwrap().x.to_bits()
    );
}

#[test]
fn simd_clone_and_baseline_give_the_same_bits() {
    // on a CPU with AVX2 the pair kernel runs its AVX2 clone unless told otherwise; on
    // one without, both runs take the baseline and the test is trivially true
    let mut a = bed_world(2);
    let mut b = bed_world(2);
    b.set_simd_dispatch(false);
    a.run(500);
    b.run(500);
    assert_eq!(fingerprint(&a), fingerprint(&b));
    assert_eq!(
        a.energy().total_j().to_bits(),
        b.energy().total_j().to_bits()
    );
}

#[test]
fn checkpoint_restart_is_bit_identical() {
    let mut a = bed_world(2);
    a.run(700);
    let ck = a.save_checkpoint().unwrap();
    a.run(800);
    let mut b = World::load_checkpoint(&ck).unwrap();
    b.set_num_threads(1).unwrap();
    b.run(800);
    assert_eq!(fingerprint(&a), fingerprint(&b));
    assert_eq!(
        a.energy().total_j().to_bits(),
        b.energy().total_j().to_bits()
    );
    assert!(World::load_checkpoint(b"garbage!!").is_err());
}

#[test]
fn coarse_particles_inserted_above_fine_ones_stay_on_top() {
    let mut s = setup(1e6, 0.25, 0.5, 0.3, 0.15, true);
    let w = &mut s.world;
    w.add_box_planes(
        Vec3::new(-0.5, -0.5, 0.0),
        Vec3::new(0.5, 0.5, 2.0),
        s.steel,
        false,
    )
    .unwrap();
    let fine = w
        .fill(&dem::FillSpec {
            region: dem::Region::Box {
                min: Vec3::new(-0.5, -0.5, 0.0),
                max: Vec3::new(0.5, 0.5, 0.5),
            },
            particle: dem::ParticleSpec {
                shape: dem::Shape::Sphere(dem::SizeDistribution::Constant(0.025)),
                material: s.coal,
            },
            count: 1500,
            velocity_m_s: Vec3::zeros(),
            seed: 1,
            attempts_per_particle: 300,
        })
        .unwrap();
    let n_fine = w.sphere_count();
    w.fill(&dem::FillSpec {
        region: dem::Region::Box {
            min: Vec3::new(-0.5, -0.5, 0.6),
            max: Vec3::new(0.5, 0.5, 1.4),
        },
        particle: dem::ParticleSpec {
            shape: dem::Shape::Sphere(dem::SizeDistribution::Constant(0.1)),
            material: s.coal,
        },
        count: 8,
        velocity_m_s: Vec3::zeros(),
        seed: 2,
        attempts_per_particle: 300,
    })
    .unwrap();
    let m0 = w.total_mass_kg();
    w.run(6000);
    let top_fine = (0..w.sphere_count())
        .filter(|&i| w.ids()[i] < n_fine as u64)
        .map(|i| w.positions()[i].z)
        .fold(0.0, f64::max);
    for i in 0..w.sphere_count() {
        if w.ids()[i] >= n_fine as u64 {
            assert!(
                w.positions()[i].z > 0.5 * top_fine,
                "coarse particle sank to z = {}",
                w.positions()[i].z
            );
        }
    }
    assert!((w.total_mass_kg() - m0).abs() < 1e-9 * m0, "mass lost");
    assert_eq!(w.contact_stats().lost_count, 0);
    assert!(fine.inserted > 1000);
}

#[test]
fn discharge_counts_mass_and_conserves_it() {
    let mut s = setup(1e6, 0.25, 0.5, 0.3, 0.15, true);
    let w = &mut s.world;
    let src = w
        .add_source(dem::Source {
            region: dem::Region::Box {
                min: Vec3::new(-0.3, -0.3, 1.0),
                max: Vec3::new(0.3, 0.3, 1.4),
            },
            particle: dem::ParticleSpec {
                shape: dem::Shape::Sphere(dem::SizeDistribution::Uniform {
                    min: 0.03,
                    max: 0.04,
                }),
                material: s.coal,
            },
            mass_rate_kg_s: 20.0,
            total_mass_kg: 10.0,
            velocity_m_s: Vec3::new(0.0, 0.0, -1.0),
            seed: 3,
            interval_steps: 50,
        })
        .unwrap();
    let d = w.add_discharge_region(Vec3::new(-2.0, -2.0, -1.0), Vec3::new(2.0, 2.0, 0.2));
    w.run(3000);
    let ins = w.source_inserted_kg(src).unwrap();
    let out = w.discharged(d).unwrap().mass_kg;
    assert!(ins > 9.5 && ins <= 10.0 + 0.5, "inserted {ins}");
    assert!(out > 0.0);
    assert!(
        (ins - out - w.total_mass_kg()).abs() < 1e-9 * ins,
        "{ins} {out} {}",
        w.total_mass_kg()
    );
}

/// Angle of repose on the shared deck (val_repose.in): 12 layers of R 0.04 spheres on a
/// 0.1 m lattice inside a steel cylinder of radius 0.6, settled 3000 steps, cylinder removed,
/// 6000 more steps. The reference is LIGGGHTS 3.8 run on the deck now, through the same flank
/// fit, when it is installed; otherwise its recorded figure (/work/shared/bench/RESULTS.md:
/// flank fit 16.8 deg, cone estimate 15.4 deg), and the test says which.
/// Same contact model as LIGGGHTS (rolling radius R* and LIGGGHTS' CDT normalisation
/// |τ| = μr·Fn·R*·|ω⊥|/|ω_rel|; with EDEM's |τ| = μr·Fn·R* the heap stood at 20.4°).
/// Slow: run with `--ignored`.
#[test]
#[ignore = "slow in debug; a few seconds in release (angle of repose vs LIGGGHTS)"]
fn angle_of_repose_matches_liggghts() {
    let limited = repose_angle(ContactModel::liggghts_cdt());
    let unlimited = repose_angle(ContactModel {
        rolling: dem::RollingModel::ConstantTorqueUnlimited,
        ..ContactModel::liggghts_cdt()
    });
    let (peer, source) = if liggghts::available() {
        let run = liggghts::run_deck("val_repose.in", &[], &[], "REPOSE done N=1056");
        let (x, r): (Vec<Vec3>, Vec<f64>) = liggghts::dump_spheres(&run.read("repose_final.dump"))
            .into_iter()
            .unzip();
        (
            repose_flank_angle(&x, &r),
            "LIGGGHTS 3.8 run on the deck now",
        )
    } else {
        (
            16.8,
            "LIGGGHTS' recorded figure: LIGGGHTS not installed, not run",
        )
    };
    eprintln!(
        "angle of repose (flank fit): {limited:.1} deg (rolling torque limited), {unlimited:.1} deg (unlimited, as LIGGGHTS); LIGGGHTS {peer:.1} deg ({source})"
    );
    // dynamic heaps of ~1000 spheres scatter by a few degrees
    assert!(
        (limited - peer).abs() < 4.0,
        "repose {limited} deg vs LIGGGHTS {peer}"
    );
    assert!(
        (unlimited - peer).abs() < 4.0,
        "repose {unlimited} deg vs LIGGGHTS {peer}"
    );
}

fn repose_angle(model: ContactModel) -> f64 {
    let mut t = MaterialTable::new();
    let coal = t
        .add_material(Material::new("coal", 0.2, 1e6, RHO))
        .unwrap();
    let steel = t
        .add_material(Material::new("steel", 0.3, 2e11 / 2.6, 7850.0))
        .unwrap();
    for (a, b) in [(coal, coal), (coal, steel), (steel, steel)] {
        t.set_interaction(a, b, Interaction::new(0.25, 0.5, 0.3).with_model(model))
            .unwrap();
    }
    let dt = 0.15 * Material::new("c", 0.2, 1e6, RHO).rayleigh_time_s(R);
    let mut w = World::new(
        WorldConfig::new(Vec3::new(-3.0, -3.0, 0.0), Vec3::new(3.0, 3.0, 1.7), dt),
        t,
    )
    .unwrap();
    w.add_plane(Vec3::zeros(), Vec3::z(), steel).unwrap();
    let cyl = w
        .add_cylinder(Vec3::zeros(), Vec3::z(), 0.6, steel)
        .unwrap();
    let mut k = 0u64;
    for iz in 0..12 {
        for iy in -6..6 {
            for ix in -6..6 {
                let x = Vec3::new(
                    (ix as f64 + 0.5) * 0.1,
                    (iy as f64 + 0.5) * 0.1,
                    (iz as f64 + 0.5) * 0.1,
                );
                if x.x.hypot(x.y) < 0.55 {
                    k += 1;
                    let j = Vec3::new(
                        ((k as f64) * 12.9898).sin() * 0.006,
                        ((k as f64) * 78.233).sin() * 0.006,
                        0.0,
                    );
                    w.add_sphere(x + j, Vec3::zeros(), Vec3::zeros(), R, coal)
                        .unwrap();
                }
            }
        }
    }
    assert_eq!(
        w.sphere_count(),
        1056,
        "same particle count as LIGGGHTS' val_repose.in"
    );
    w.run(3000);
    w.set_wall_enabled(cyl, false).unwrap();
    w.run(6000);
    repose_flank_angle(w.positions(), w.radii())
}

/// The flank fit of /work/shared/bench/repose_angle.py: radial bins of 0.08 m, highest top in
/// each, linear fit between 20 % and 80 % of the heap height.
pub fn repose_flank_angle(x: &[Vec3], r: &[f64]) -> f64 {
    let n = x.len() as f64;
    let cx = x.iter().map(|p| p.x).sum::<f64>() / n;
    let cy = x.iter().map(|p| p.y).sum::<f64>() / n;
    let dr = 0.08;
    let rad: Vec<f64> = x.iter().map(|p| (p.x - cx).hypot(p.y - cy)).collect();
    let nb = (rad.iter().copied().fold(0.0, f64::max) / dr) as usize + 1;
    let (mut rb, mut hb) = (vec![], vec![]);
    for k in 0..nb {
        let sel: Vec<usize> = (0..x.len())
            .filter(|&i| rad[i] >= k as f64 * dr && rad[i] < (k + 1) as f64 * dr)
            .collect();
        if sel.len() >= 3 {
            rb.push((k as f64 + 0.5) * dr);
            hb.push(
                sel.iter()
                    .map(|&i| x[i].z + r[i])
                    .fold(f64::NEG_INFINITY, f64::max),
            );
        }
    }
    let h = hb.iter().copied().fold(0.0, f64::max);
    let pts: Vec<(f64, f64)> = rb
        .iter()
        .zip(&hb)
        .filter(|(_, y)| **y > 0.2 * h && **y < 0.8 * h)
        .map(|(a, b)| (*a, *b))
        .collect();
    let m = pts.len() as f64;
    let (sx, sy) = (
        pts.iter().map(|p| p.0).sum::<f64>(),
        pts.iter().map(|p| p.1).sum::<f64>(),
    );
    let sxx = pts.iter().map(|p| p.0 * p.0).sum::<f64>();
    let sxy = pts.iter().map(|p| p.0 * p.1).sum::<f64>();
    let slope = (m * sxy - sx * sy) / (m * sxx - sx * sx);
    (-slope).atan().to_degrees()
}

#[test]
fn linear_cohesion_subtracts_k_times_overlap_area() {
    // Two spheres at rest with overlap delta, no gravity, e = 1: the normal force is the
    // Hertz force minus k*pi*a^2, a the radius of the circle where the spheres intersect.
    let k = 2.0e5; // J/m^3
    let delta = 2e-4;
    let mut t = MaterialTable::new();
    let coal = t
        .add_material(Material::new("coal", 0.2, 1e6, RHO))
        .unwrap();
    t.set_interaction(coal, coal, Interaction::new(1.0, 0.0, 0.0).with_cohesion(k))
        .unwrap();
    let dt = 1e-3 * Material::new("c", 0.2, 1e6, RHO).rayleigh_time_s(R);
    let mut cfg = WorldConfig::new(Vec3::repeat(-1.0), Vec3::repeat(1.0), dt);
    cfg.gravity_m_s2 = Vec3::zeros();
    let mut w = World::new(cfg, t).unwrap();
    let d = 2.0 * R - delta;
    let a = w
        .add_sphere(
            Vec3::new(-d / 2.0, 0.0, 0.0),
            Vec3::zeros(),
            Vec3::zeros(),
            R,
            coal,
        )
        .unwrap();
    w.add_sphere(
        Vec3::new(d / 2.0, 0.0, 0.0),
        Vec3::zeros(),
        Vec3::zeros(),
        R,
        coal,
    )
    .unwrap();
    w.step();
    let i = w.index_of(a).unwrap();
    // geometry after the (tiny) first step
    let dist = (w.positions()[1] - w.positions()[0]).norm();
    let dl = 2.0 * R - dist;
    let f_el = 4.0 / 3.0 * e_star(1e6, 0.2) * (R / 2.0).sqrt() * dl.powf(1.5);
    let a2 = R * R - (dist / 2.0).powi(2);
    let f_th = f_el - k * std::f64::consts::PI * a2;
    // force on sphere a (at -x) along -x is the repulsion
    let f = -w.forces()[i].x;
    assert!(f_th < 0.0, "test must be cohesion dominated: {f_th}");
    assert!(((f - f_th) / f_th).abs() < 1e-6, "force {f} vs {f_th}");
}
