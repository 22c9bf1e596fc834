//! A small hopper-on-belt feeder in this engine and in LIGGGHTS 3.8 on the same set-up (deck
//! `bench/val_hopper_belt.in`): the mass flow a belt draws out of a hopper under a front gate,
//! and the horizontal force of the material on the belt.
//!
//! Geometry (frame as the feeder DEM: x along the belt to the head end, z up from the belt's
//! top surface): a rectangular hopper [`HOPPER_L_M`] long and [`WIDTH_M`] wide with vertical
//! walls — back wall x = 0 (plane), side walls y = ±W/2 (planes, running on past the hopper
//! as the skirts), front gate x = L (mesh) from [`GATE_H_M`] above the belt up. The hopper
//! has no bottom: the belt (a flat rubber mesh at z = 0, from the back wall to the head end
//! [`HEAD_END_M`]) is its floor, and the material it carries out leaves under the gate as a
//! bed of about the gate height. Material falling off the head end leaves the domain (the
//! same box in both engines) and is deleted.
//!
//! The belt is a conveyor surface: the mesh stays in place and material in contact is dragged
//! at the surface velocity v along x ([`World::set_conveyor_velocity`]; LIGGGHTS 3.8
//! `fix mesh/surface/stress … surface_vel v 0 0`). It rests while the fill settles and then
//! starts at full speed (both engines drop the belt's and the gate's tangential contact
//! history then: LIGGGHTS re-defines its mesh walls, the engine calls
//! [`World::reset_wall_contact_history`]).
//!
//! Particles: the calibrated coal of the peer checks (`common::coal`: density, shear modulus,
//! friction, restitution, radius band of `models/cv014.toml` scaled by [`RADIUS_SCALE`]),
//! steel walls, a rubber belt (G 1e6 Pa, coal–rubber μs of the calibration). Contact law of
//! both engines: LIGGGHTS 3.8's `hertz tangential history rolling_friction cdt`
//! ([`common::coal::peer_law`]), rolling friction μr on coal–coal and coal–wall pairs.
//!
//! Each fill (seed) is packed into the hopper in this engine ([`World::fill_pack`]) and the
//! same spheres are written to a LIGGGHTS data file. In each engine: settle on the resting
//! belt, start the belt, and after a start-up transient measure over a steady window the mass
//! flow past a counting plane downstream of the gate (−d/dt of the mass upstream of it,
//! least squares over the blocks' ends) and the block-averaged force on the belt.
//!
//! Measured (LIGGGHTS 3.8.0 from Debian, one core each; ≈ 1910 spheres per fill): mass flow
//! ours 0.3887 ± 0.0072 kg/s, LIGGGHTS 0.3885 ± 0.0057 kg/s; horizontal force on the belt
//! ours −4.78 ± 0.21 N, LIGGGHTS −4.47 ± 0.14 N; Δ +0.0002 kg/s within ± 0.0292 and
//! −0.30 N within ± 0.80 (Welch 95 %). Both engines draw 0.74–0.80 × the continuity estimate
//! ρ_bulk·W·h_gate·v (ρ_bulk ≈ 840 kg/m³). ≈ 40 s per run in this engine, ≈ 85 s in LIGGGHTS.
//!
//! Slow: `cargo test --release -p dem --test hopper_on_belt -- --ignored --nocapture`.

mod common;

use common::coal::{Coal, E_COAL_COAL, E_COAL_RUBBER, E_COAL_STEEL, NU_COAL, peer_law};
use common::liggghts::{self, DataAtom};
use common::stats::{Replicates, slope, welch_95};
use dem::{
    Interaction, Material, MaterialTable, PackSpec, ParticleSpec, Region, Shape, SizeDistribution,
    TriMesh, Vec3, World, WorldConfig,
};

/// Sphere radii: the scenario's fine band (0.045–0.050 m) × this, 4.5–5.0 mm, so that a hopper
/// of ≈ 2000 spheres is ≈ 16 particle diameters long and 10 wide.
const RADIUS_SCALE: f64 = 0.1;
/// Hopper length and width (the skirts' spacing) \[m\].
const HOPPER_L_M: f64 = 0.15;
const WIDTH_M: f64 = 0.10;
/// Gate height above the belt \[m\]: ≈ 4 diameters.
const GATE_H_M: f64 = 0.04;
/// Top of the gate \[m\] (above the fill).
const GATE_TOP_M: f64 = 0.25;
/// Head end of the belt \[m\].
const HEAD_END_M: f64 = 0.30;
/// Counting plane of the mass flow, x \[m\]: 5 diameters past the gate, ahead of the head
/// end.
const COUNT_X_M: f64 = 0.20;
/// Belt surface speed \[m/s\].
const V_BELT_M_S: f64 = 0.15;
/// The pack fill: solid fraction in the box of the hopper from the belt to this height.
const FILL_PHI: f64 = 0.33;
const FILL_TOP_M: f64 = 0.21;
/// Bulk density sample box (after settling, particle centres inside; away from the walls by
/// ≥ 2 diameters and below the settled level) \[m\].
const BULK_MIN: [f64; 3] = [0.02, -0.04, 0.005];
const BULK_MAX: [f64; 3] = [0.13, 0.04, 0.06];
/// Settling time on the resting belt \[s\] (the fill falls ≤ 0.2 m: ≈ 0.2 s, then comes to
/// rest).
const SETTLE_S: f64 = 0.45;
/// Belt running time, averaging block and start of the steady window after the belt starts
/// \[s\]: the flow past the counting plane ramps up over the first ≈ 0.35 s in both engines
/// (the heap that formed ahead of the gate while the belt rested is carried off and the bed
/// under the gate forms; the blocks' flows are printed).
const BELT_S: f64 = 1.0;
const BLOCK_S: f64 = 0.05;
const STEADY_FROM_S: f64 = 0.4;
/// Fills (seeds of the pack fill) per engine.
const SEEDS: [u64; 3] = [1, 2, 3];
/// Bounds of the mass flow over the continuity estimate ρ_bulk·W·h_gate·v
/// ([`assert_continuity`]).
const CONTINUITY_LOWER: f64 = 0.5;
const CONTINUITY_UPPER: f64 = 1.05;
/// Verlet skin (both engines) \[m\]: ≈ R/2.
const SKIN_M: f64 = 0.002;

/// The calibrated particles and the schedule in steps.
struct Case {
    coal: Coal,
    r_min: f64,
    r_max: f64,
    dt: f64,
    settle_steps: u64,
    block_steps: u64,
    blocks: usize,
    steady_from_block: usize,
}

impl Case {
    fn new() -> Self {
        let coal = Coal::calibrated();
        let (r_min, r_max) = (coal.r_min * RADIUS_SCALE, coal.r_max * RADIUS_SCALE);
        let dt = coal.time_step_s(r_min);
        let steps = |s: f64| (s / dt).round() as u64;
        let block_steps = steps(BLOCK_S);
        Self {
            coal,
            r_min,
            r_max,
            dt,
            // a whole number of blocks, so that LIGGGHTS' `fix ave/time` (which ends its
            // blocks on multiples of NBLOCK) averages the same steps as the engine
            settle_steps: steps(SETTLE_S).div_ceil(block_steps) * block_steps,
            block_steps,
            blocks: (BELT_S / BLOCK_S).round() as usize,
            steady_from_block: (STEADY_FROM_S / BLOCK_S).round() as usize,
        }
    }

    fn belt_rubber() -> Material {
        Material::rubber_optimised()
    }

    /// The material table of the comparison: 0 coal, 1 steel, 2 rubber (LIGGGHTS' atom types
    /// 1–3), the peer contact law for every pair.
    fn materials(&self) -> MaterialTable {
        let c = &self.coal;
        let mut t = MaterialTable::new();
        let coal = t.add_material(c.material()).unwrap();
        let steel = t.add_material(Material::steel()).unwrap();
        let rubber = t.add_material(Self::belt_rubber()).unwrap();
        let i = |e, mu_s, mu_r| Interaction::new(e, mu_s, mu_r).with_model(peer_law());
        t.set_interaction(coal, coal, i(E_COAL_COAL, c.mu_s_coal_coal, c.mu_r))
            .unwrap();
        t.set_interaction(coal, steel, i(E_COAL_STEEL, c.mu_s_coal_steel, c.mu_r))
            .unwrap();
        t.set_interaction(coal, rubber, i(E_COAL_RUBBER, c.mu_s_coal_rubber, c.mu_r))
            .unwrap();
        for (a, b) in [(steel, steel), (steel, rubber), (rubber, rubber)] {
            t.set_interaction(a, b, i(0.5, 0.0, 0.0)).unwrap();
        }
        t
    }

    fn world(&self) -> World {
        let (lo, hi) = domain();
        let mut cfg = WorldConfig::new(lo, hi, self.dt);
        cfg.skin_m = SKIN_M;
        let mut w = World::new(cfg, self.materials()).unwrap();
        w.set_num_threads(1).unwrap();
        w
    }

    /// Time since the belt started at the end of block `k` \[s\].
    fn t_at_block_end(&self, k: usize) -> f64 {
        (k + 1) as f64 * self.block_steps as f64 * self.dt
    }
}

/// The domain (LIGGGHTS' box) \[m\]: material that falls off the head end leaves it through
/// x = head end + 0.01 or below the belt, and is deleted.
fn domain() -> (Vec3, Vec3) {
    (
        Vec3::new(-0.01, -0.5 * WIDTH_M - 0.01, -0.05),
        Vec3::new(HEAD_END_M + 0.01, 0.5 * WIDTH_M + 0.01, GATE_TOP_M + 0.05),
    )
}

/// The belt: the floor of the hopper and the carrying run to the head end.
fn belt() -> TriMesh {
    let y = 0.5 * WIDTH_M + 0.005;
    TriMesh::rectangle_z(-0.005, HEAD_END_M, -y, y, 0.0).unwrap()
}

/// The front gate: x = L from the gate height up, across the skirts.
fn gate() -> TriMesh {
    let y = 0.5 * WIDTH_M + 0.005;
    TriMesh::quad(
        Vec3::new(HOPPER_L_M, -y, GATE_H_M),
        Vec3::new(HOPPER_L_M, y, GATE_H_M),
        Vec3::new(HOPPER_L_M, y, GATE_TOP_M),
        Vec3::new(HOPPER_L_M, -y, GATE_TOP_M),
    )
    .unwrap()
}

/// One fill: this engine's pack fill of the hopper (seeded), at rest; atom type 1 (coal).
fn fill(case: &Case, seed: u64) -> Vec<DataAtom> {
    let mut w = case.world();
    let m = 1.05 * case.r_max;
    let rep = w
        .fill_pack(&PackSpec {
            region: Region::Box {
                min: Vec3::new(m, -0.5 * WIDTH_M + m, m),
                max: Vec3::new(HOPPER_L_M - m, 0.5 * WIDTH_M - m, FILL_TOP_M),
            },
            particle: ParticleSpec {
                shape: Shape::Sphere(SizeDistribution::Uniform {
                    min: case.r_min,
                    max: case.r_max,
                }),
                material: dem::MaterialId(0),
            },
            volume_fraction: FILL_PHI,
            velocity_m_s: Vec3::zeros(),
            seed,
            max_attempts: 0,
        })
        .unwrap();
    assert!(rep.target_reached, "pack fill of seed {seed}: {rep:?}");
    w.positions()
        .iter()
        .zip(w.radii())
        .map(|(&x, &radius)| DataAtom {
            atom_type: 1,
            x,
            v: Vec3::zeros(),
            radius,
            density: case.coal.rho_kg_m3,
        })
        .collect()
}

/// What one run measured.
struct Feed {
    /// Spheres of the fill.
    n: usize,
    /// Bulk density in the hopper after settling \[kg/m³\].
    rho_bulk: f64,
    /// Mass flow past the counting plane over the steady window \[kg/s\].
    q_kg_s: f64,
    /// Mean force of the material on the belt over the window, x and z \[N\].
    fx_n: f64,
    fz_n: f64,
    /// Mass upstream of the counting plane at the window's end \[kg\].
    m_up_end_kg: f64,
    /// Mass flow of each block (printed as a steadiness check) \[kg/s\].
    q_blocks: Vec<f64>,
    wall_s: f64,
}

impl Feed {
    /// The continuity estimate ρ_bulk·W·h_gate·v \[kg/s\].
    fn q_continuity(&self) -> f64 {
        self.rho_bulk * WIDTH_M * GATE_H_M * V_BELT_M_S
    }
}

fn bulk_volume_m3() -> f64 {
    (0..3).map(|k| BULK_MAX[k] - BULK_MIN[k]).product()
}

/// The steady window of a run from the belt force blocks (x, z) and the mass upstream of the
/// counting plane at each block's end.
fn steady(
    case: &Case,
    n: usize,
    rho_bulk: f64,
    force: &[[f64; 2]],
    m_up: &[f64],
    wall_s: f64,
) -> Feed {
    assert_eq!(force.len(), case.blocks, "belt force blocks");
    assert_eq!(m_up.len(), case.blocks, "mass blocks");
    let k0 = case.steady_from_block;
    let wf = &force[k0..];
    let mean = |j: usize| wf.iter().map(|f| f[j]).sum::<f64>() / wf.len() as f64;
    // the window starts at the end of block k0 − 1
    let pts: Vec<(f64, f64)> = (k0 - 1..case.blocks)
        .map(|k| (case.t_at_block_end(k), m_up[k]))
        .collect();
    let q_blocks = (1..case.blocks)
        .map(|k| (m_up[k - 1] - m_up[k]) / (case.block_steps as f64 * case.dt))
        .collect();
    Feed {
        n,
        rho_bulk,
        q_kg_s: -slope(&pts).0,
        fx_n: mean(0),
        fz_n: mean(1),
        m_up_end_kg: m_up[case.blocks - 1],
        q_blocks,
        wall_s,
    }
}

/// This engine on one fill.
fn run_ours(case: &Case, atoms: &[DataAtom]) -> Feed {
    let t0 = std::time::Instant::now();
    let mut w = case.world();
    let (coal, steel, rubber) = (dem::MaterialId(0), dem::MaterialId(1), dem::MaterialId(2));
    w.add_plane(Vec3::zeros(), Vec3::x(), steel).unwrap();
    w.add_plane(Vec3::new(0.0, -0.5 * WIDTH_M, 0.0), Vec3::y(), steel)
        .unwrap();
    w.add_plane(Vec3::new(0.0, 0.5 * WIDTH_M, 0.0), -Vec3::y(), steel)
        .unwrap();
    let gate = w.add_mesh(gate(), steel).unwrap();
    let belt = w.add_mesh(belt(), rubber).unwrap();
    for a in atoms {
        w.add_sphere(a.x, a.v, Vec3::zeros(), a.radius, coal)
            .unwrap();
    }
    w.run(case.settle_steps);
    assert_eq!(
        w.contact_stats().lost_count,
        0,
        "particles left the hopper while settling"
    );
    let (lo, hi) = (Vec3::from(BULK_MIN), Vec3::from(BULK_MAX));
    let bulk_kg: f64 = (0..w.sphere_count())
        .filter(|&i| {
            let x = w.positions()[i];
            (0..3).all(|k| x[k] >= lo[k] && x[k] <= hi[k])
        })
        .map(|i| w.mass_of(i))
        .sum();
    // LIGGGHTS re-defines its mesh walls (belt and gate) to start the belt
    w.reset_wall_contact_history(belt).unwrap();
    w.reset_wall_contact_history(gate).unwrap();
    w.set_conveyor_velocity(belt, Vec3::new(V_BELT_M_S, 0.0, 0.0))
        .unwrap();
    let mut force = vec![];
    let mut m_up = vec![];
    for _ in 0..case.blocks {
        w.start_wall_force_average(belt).unwrap();
        w.run(case.block_steps);
        let f = w.wall_force_average(belt).unwrap().force_n;
        force.push([f.x, f.z]);
        m_up.push(
            (0..w.sphere_count())
                .filter(|&i| w.positions()[i].x < COUNT_X_M)
                .map(|i| w.mass_of(i))
                .sum(),
        );
    }
    steady(
        case,
        atoms.len(),
        bulk_kg / bulk_volume_m3(),
        &force,
        &m_up,
        t0.elapsed().as_secs_f64(),
    )
}

/// LIGGGHTS 3.8 on the same fill.
fn run_liggghts(case: &Case, atoms: &[DataAtom]) -> Feed {
    let (lo, hi) = domain();
    let coal = case.coal.material();
    let steel = Material::steel();
    let rubber = Case::belt_rubber();
    let c = &case.coal;
    let f = |x: f64| format!("{x:?}");
    let belt_steps = case.blocks as u64 * case.block_steps;
    let vars = [
        ("LH", f(HOPPER_L_M)),
        ("W", f(WIDTH_M)),
        ("XC", f(COUNT_X_M)),
        ("BX0", f(BULK_MIN[0])),
        ("BX1", f(BULK_MAX[0])),
        ("BY", f(BULK_MAX[1])),
        ("BZ0", f(BULK_MIN[2])),
        ("BZ1", f(BULK_MAX[2])),
        ("DT", f(case.dt)),
        ("SKIN", f(SKIN_M)),
        ("NSETTLE", case.settle_steps.to_string()),
        ("NBELT", belt_steps.to_string()),
        ("NBLOCK", case.block_steps.to_string()),
        ("VBELT", f(V_BELT_M_S)),
        ("ECOAL", f(coal.youngs_modulus_pa())),
        ("NUCOAL", f(NU_COAL)),
        ("ESTEEL", f(steel.youngs_modulus_pa())),
        ("NUSTEEL", f(steel.poisson_ratio)),
        ("ERUB", f(rubber.youngs_modulus_pa())),
        ("NURUB", f(rubber.poisson_ratio)),
        ("ECC", f(E_COAL_COAL)),
        ("ECS", f(E_COAL_STEEL)),
        ("ECR", f(E_COAL_RUBBER)),
        ("MUCC", f(c.mu_s_coal_coal)),
        ("MUCS", f(c.mu_s_coal_steel)),
        ("MUCR", f(c.mu_s_coal_rubber)),
        ("MURCC", f(c.mu_r)),
        ("MURCS", f(c.mu_r)),
        ("MURCR", f(c.mu_r)),
    ];
    assert_eq!(
        BULK_MIN[1], -BULK_MAX[1],
        "the deck's bulk box is symmetric in y"
    );
    let files = [
        ("hopper_belt.data", liggghts::data_file(lo, hi, 3, atoms)),
        ("belt.stl", liggghts::stl_ascii("belt", &belt())),
        ("gate.stl", liggghts::stl_ascii("gate", &gate())),
    ];
    let run = liggghts::run_deck("val_hopper_belt.in", &files, &vars, "HOPPER_BELT done");
    let bulk_kg: f64 = run
        .stdout
        .lines()
        .find_map(|l| l.strip_prefix("HOPPER_BELT bulk_mass_kg "))
        .and_then(|v| v.trim().parse().ok())
        .expect("bulk mass line");
    let at_block_end = |rows: Vec<(u64, Vec<f64>)>| -> Vec<Vec<f64>> {
        (0..case.blocks)
            .map(|k| {
                let step = case.settle_steps + (k as u64 + 1) * case.block_steps;
                rows.iter()
                    .find(|r| r.0 == step)
                    .unwrap_or_else(|| panic!("no ave/time row at step {step}"))
                    .1
                    .clone()
            })
            .collect()
    };
    let force: Vec<[f64; 2]> = at_block_end(liggghts::ave_time_rows(&run.read("belt_force.txt")))
        .into_iter()
        .map(|v| [v[0], v[2]])
        .collect();
    let m_up: Vec<f64> = at_block_end(liggghts::ave_time_rows(&run.read("mass_up.txt")))
        .into_iter()
        .map(|v| v[0])
        .collect();
    steady(
        case,
        atoms.len(),
        bulk_kg / bulk_volume_m3(),
        &force,
        &m_up,
        run.wall_s,
    )
}

/// Physics, independent of LIGGGHTS: mass conservation through the gate's opening. In
/// steady draw-out every grain leaving the hopper passes under the gate's lip, through the
/// cross-section W × h_gate, at most at the belt speed (nothing outruns the belt it rests
/// on) and at most at the hopper's bulk density (the sample box sits at the hopper's bottom,
/// where the bed is densest; the bed dilates as it shears out under the lip). So
/// Q ≤ ρ_bulk·W·h_gate·v, the continuity estimate (plus [`CONTINUITY_UPPER`]'s margin for
/// the sample box's scatter). Below: the bed is held at the belt by the coal–rubber μs 1.26
/// (above the coal–coal 1.155) and at worst at rest at the lip, and its velocity profile
/// rises monotonically to the belt, so its mean speed is at least about half the belt's:
/// Q ≥ [`CONTINUITY_LOWER`] × the estimate. A belt slipping under the material, a gate bed
/// that does not form or a wrong mass count fails it. Measured in both engines:
/// 0.74–0.80 × the estimate (the top of the bed shears against the material held back by
/// the gate), so a ±25 % band about 1 would not hold.
fn assert_continuity(label: &str, r: &Feed) {
    let ratio = r.q_kg_s / r.q_continuity();
    assert!(
        (CONTINUITY_LOWER..=CONTINUITY_UPPER).contains(&ratio),
        "{label}: mass flow {:.4} kg/s is {ratio:.3} × the continuity estimate {:.4} kg/s \
         (ρ_bulk {:.0} kg/m³), outside {CONTINUITY_LOWER}–{CONTINUITY_UPPER}",
        r.q_kg_s,
        r.q_continuity(),
        r.rho_bulk
    );
}

fn print_runs(label: &str, runs: &[Feed]) {
    for (s, r) in SEEDS.iter().zip(runs) {
        let trend: Vec<String> = r.q_blocks.iter().map(|q| format!("{q:.3}")).collect();
        eprintln!(
            "  {label:<13} fill {s}: N {}, ρ_bulk {:.1} kg/m³, Q {:.4} kg/s ({:.3} × continuity \
             {:.4}), belt Fx {:+.3} N Fz {:+.3} N, left upstream {:.3} kg, {:.0} s wall; \
             Q by block [kg/s]: {}",
            r.n,
            r.rho_bulk,
            r.q_kg_s,
            r.q_kg_s / r.q_continuity(),
            r.q_continuity(),
            r.fx_n,
            r.fz_n,
            r.m_up_end_kg,
            r.wall_s,
            trend.join(" ")
        );
    }
}

fn row(label: &str, q: &Replicates, fx: &Replicates) {
    eprintln!(
        "  {label:<13} Q {:.4} ± {:.4} kg/s (SD {:.4})   belt Fx {:+.4} ± {:.4} N (SD {:.4}), {} fills",
        q.mean, q.se, q.sd, fx.mean, fx.se, fx.sd, q.n
    );
}

fn stats(runs: &[Feed]) -> (Replicates, Replicates) {
    (
        Replicates::of(&runs.iter().map(|r| r.q_kg_s).collect::<Vec<_>>()),
        Replicates::of(&runs.iter().map(|r| r.fx_n).collect::<Vec<_>>()),
    )
}

#[test]
#[ignore = "slow: ≈ 7 min on one core (3 fills × 1.2e5 steps of ≈ 1910 spheres in each engine; hopper-on-belt feeder vs LIGGGHTS)"]
fn hopper_on_belt_matches_liggghts() {
    let case = Case::new();
    eprintln!(
        "hopper on belt: hopper {HOPPER_L_M} × {WIDTH_M} m, gate {GATE_H_M} m over the belt, \
         belt {V_BELT_M_S} m/s, spheres R {:.4}–{:.4} m, μs coal–coal {} coal–steel {} \
         coal–rubber {}, μr {}, Δt {:.4e} s; settle {} steps, belt {} blocks of {} steps, \
         window from {STEADY_FROM_S} s to {BELT_S} s; counting plane x = {COUNT_X_M} m",
        case.r_min,
        case.r_max,
        case.coal.mu_s_coal_coal,
        case.coal.mu_s_coal_steel,
        case.coal.mu_s_coal_rubber,
        case.coal.mu_r,
        case.dt,
        case.settle_steps,
        case.blocks,
        case.block_steps
    );
    let fills: Vec<Vec<DataAtom>> = SEEDS.iter().map(|&s| fill(&case, s)).collect();
    let ours: Vec<Feed> = fills.iter().map(|a| run_ours(&case, a)).collect();
    print_runs("ours", &ours);
    let theirs: Option<Vec<Feed>> =
        liggghts::available().then(|| fills.iter().map(|a| run_liggghts(&case, a)).collect());
    if let Some(l) = &theirs {
        print_runs("LIGGGHTS 3.8", l);
    }
    let (oq, of) = stats(&ours);
    eprintln!("mass flow past x = {COUNT_X_M} m and horizontal force of the material on the belt:");
    row("ours", &oq, &of);
    let lst = theirs.as_ref().map(|l| stats(l));
    if let Some((lq, lf)) = &lst {
        row("LIGGGHTS 3.8", lq, lf);
    }
    let (Some(l), Some((lq, lf))) = (&theirs, &lst) else {
        for (s, r) in SEEDS.iter().zip(&ours) {
            assert_continuity(&format!("ours, fill {s}"), r);
        }
        liggghts::skip_notice("hopper_on_belt_matches_liggghts");
        return;
    };
    // Tolerance from the measured scatter: Welch's t at 95 % on the fill-to-fill SEs of both
    // engines (no assumed figure).
    let (dq, tq, nq) = welch_95(&oq, lq);
    let (df, tf, nf) = welch_95(&of, lf);
    eprintln!(
        "  ours − LIGGGHTS: ΔQ {dq:+.4} kg/s ({:+.1} %), tolerance ± {tq:.4} (Welch 95 %, ν {nq:.1}); \
         ΔFx {df:+.4} N ({:+.1} %), tolerance ± {tf:.4} (ν {nf:.1})",
        100.0 * dq / lq.mean,
        100.0 * df / lf.mean
    );
    for (s, r) in SEEDS.iter().zip(&ours) {
        assert_continuity(&format!("ours, fill {s}"), r);
    }
    for (s, r) in SEEDS.iter().zip(l) {
        assert_continuity(&format!("LIGGGHTS, fill {s}"), r);
    }
    assert!(
        dq.abs() <= tq,
        "mass flow: ours {:.4} ± {:.4} vs LIGGGHTS {:.4} ± {:.4} kg/s: |Δ| {:.4} > {tq:.4}",
        oq.mean,
        oq.se,
        lq.mean,
        lq.se,
        dq.abs()
    );
    assert!(
        df.abs() <= tf,
        "belt force: ours {:+.4} ± {:.4} vs LIGGGHTS {:+.4} ± {:.4} N: |Δ| {:.4} > {tf:.4}",
        of.mean,
        of.se,
        lf.mean,
        lf.se,
        df.abs()
    );
}
