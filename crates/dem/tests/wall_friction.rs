//! Wall friction of the calibrated coal on steel, in this engine and in LIGGGHTS 3.8 on the
//! same set-up (deck `bench/val_wall_friction.in`): a Jenike-type wall test.
//!
//! A bed of the calibrated coal spheres (radii, particle density and shear modulus of
//! `models/cv014.toml`, friction of `models/dem_calibration.toml`, restitution of the feeder
//! DEM's materials) under a lid of heavier spheres rests on a flat steel plate inside four
//! frictionless side walls (they hold the bed in place without carrying its weight). After
//! settling, the plate's surface slides along x at a constant slow speed (a conveyor surface:
//! the plate stays in place, so no edge passes under the bed) and the force the particles
//! exert on it is averaged in blocks. μw,eff = −Fx / −Fz over the last 0.2 m of a 0.5 m slide,
//! φw = atan μw,eff. Both engines start from the same particles (positions, radii, densities,
//! written to a LIGGGHTS data file) and run the same time step, contact law and schedule.
//!
//! Contact law of the comparison: Hertz–Mindlin with viscous damping, tangential history with
//! the Coulomb limit, and LIGGGHTS 3.8's `rolling_friction cdt` (R* in the torque, no
//! no-reversal limit: [`RollingModel::ConstantTorqueUnlimited`] with
//! [`RollingRadius::Effective`]). The product's own rolling law (EDEM: each particle's radius,
//! torque limited) has no LIGGGHTS 3.8 equivalent; it is run in this engine alone and printed
//! beside the comparison.
//!
//! Measured (LIGGGHTS 3.8.0 from Debian, one core each): ours 0.3819 ± 0.0030 (φw 20.9°),
//! LIGGGHTS 0.3649 ± 0.0055 (20.1°), Δ +0.0170 within ± 0.0199 (Welch 95 %); the product's
//! rolling law 0.3514 ± 0.0048 (19.4°); the coal's lab φw is 46° (tan 1.04, above the
//! contact's μs 0.49: no bed of these spheres reaches it on a flat plate). The plate speed is
//! not yet quasi-static (see [`V_SLIDE_M_S`]; the rate check fails).
//!
//! Slow: `cargo test --release -p dem --test wall_friction -- --ignored`.

mod common;

use common::coal::{Coal, E_COAL_COAL, E_COAL_STEEL, NU_COAL, peer_law};
use common::liggghts::{self, DataAtom};
use common::stats::{Replicates, slope, t975, welch_95};
use dem::{ContactModel, Interaction, Material, MaterialTable, TriMesh, Vec3, World, WorldConfig};
use rand::{Rng, SeedableRng};

/// The lid's particle density over the coal's: the lid is 2 of the 6 particle layers and
/// carries most of the normal load (≈ 12 kPa on the plate, the order of the feeder's belt
/// pressure under the outlet).
const LID_DENSITY_FACTOR: f64 = 8.0;
/// Square cell side \[m\] (the side walls at 0 and L in x and y).
const CELL_M: f64 = 1.0;
/// Coal and lid particle counts.
const N_COAL: usize = 324;
const N_LID: usize = 162;
/// Plate surface speed \[m/s\]: inertial number I = v·√(ρp/σn) ≈ 1.5e-3 at σn ≈ 12 kPa. Not
/// slow enough: at half of it this engine's μw,eff is 0.026 lower (0.3557 ± 0.0036), beyond
/// the scatter, and `wall_friction_does_not_depend_on_the_plate_speed` fails.
const V_SLIDE_M_S: f64 = 0.004;
/// Settling time before the plate moves \[s\].
const SETTLE_S: f64 = 1.5;
/// Slide distance \[m\] and the start of the averaging window: μw,eff rises from ≈ 0.18 over
/// the first ≈ 0.3 m of slide while the bed over the plate rearranges. In the window (the
/// last 0.2 m) LIGGGHTS' runs have levelled (trend −0.010 … +0.009 per 0.1 m), this engine's
/// still rise (+0.007 … +0.037 per 0.1 m). The likely cause is the closed cell: the bed over
/// the plate keeps rearranging against its end walls; a cell periodic along the slide would
/// remove them, and `dem` has no periodic boundaries. The trend of every run is printed.
const SLIDE_M: f64 = 0.50;
const STEADY_FROM_M: f64 = 0.30;
/// Blocks of the force average in the averaging window.
const STEADY_BLOCKS: usize = 20;
/// Fills (seeds of the random placement) per engine.
const SEEDS: [u64; 3] = [1, 2, 3];

/// The calibrated particles and the schedule in steps.
struct Case {
    mu_s_coal_coal: f64,
    mu_s_coal_steel: f64,
    mu_r: f64,
    /// Plate surface speed \[m/s\].
    v_slide_m_s: f64,
    g_coal_pa: f64,
    rho_coal: f64,
    r_min: f64,
    r_max: f64,
    dt: f64,
    settle_steps: u64,
    block_steps: u64,
    blocks: usize,
    steady_from_block: usize,
}

impl Case {
    fn calibrated(v_slide_m_s: f64) -> Self {
        let coal = Coal::calibrated();
        let (r_min, r_max) = (coal.r_min, coal.r_max);
        let (g_coal_pa, rho_coal) = (coal.g_pa, coal.rho_kg_m3);
        // Δt as the feeder DEM: the scenario's fraction of the smallest sphere's Rayleigh time
        let dt = coal.time_step_s(r_min);
        let steps = |s: f64| (s / dt).round() as u64;
        let window = SLIDE_M - STEADY_FROM_M;
        let block_steps = steps(window / STEADY_BLOCKS as f64 / v_slide_m_s);
        let blocks = (steps(SLIDE_M / v_slide_m_s) / block_steps) as usize;
        Self {
            mu_s_coal_coal: coal.mu_s_coal_coal,
            mu_s_coal_steel: coal.mu_s_coal_steel,
            mu_r: coal.mu_r,
            v_slide_m_s,
            g_coal_pa,
            rho_coal,
            r_min,
            r_max,
            dt,
            // a whole number of blocks, so that LIGGGHTS' `fix ave/time` (which ends its
            // blocks on multiples of NBLOCK) averages the same steps as the engine
            settle_steps: steps(SETTLE_S).div_ceil(block_steps) * block_steps,
            block_steps,
            blocks,
            steady_from_block: blocks - STEADY_BLOCKS,
        }
    }

    fn coal(&self) -> Material {
        Material::new("coal", NU_COAL, self.g_coal_pa, self.rho_coal)
    }

    /// Slide distance at the end of block `k` \[m\].
    fn slide_at_block_end(&self, k: usize) -> f64 {
        (k + 1) as f64 * self.block_steps as f64 * self.dt * self.v_slide_m_s
    }
}

/// One fill: random non-overlapping placement (seeded), coal in the lower 0.6 m, the lid
/// above; atom types 1 coal, 2 lid.
fn fill(case: &Case, seed: u64) -> Vec<DataAtom> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut atoms: Vec<DataAtom> = Vec::with_capacity(N_COAL + N_LID);
    let m = 0.05;
    for (n, z0, z1, atom_type, density) in [
        (N_COAL, 0.05, 0.65, 1, case.rho_coal),
        (N_LID, 0.70, 1.0, 2, case.rho_coal * LID_DENSITY_FACTOR),
    ] {
        let mut placed = 0;
        while placed < n {
            let r = rng.random_range(case.r_min..case.r_max);
            let x = Vec3::new(
                rng.random_range(m..CELL_M - m),
                rng.random_range(m..CELL_M - m),
                rng.random_range(z0..z1),
            );
            if atoms.iter().all(|a| (a.x - x).norm() >= a.radius + r) {
                atoms.push(DataAtom {
                    atom_type,
                    x,
                    v: Vec3::zeros(),
                    radius: r,
                    density,
                });
                placed += 1;
            }
        }
    }
    atoms
}

/// The steel plate: a square 0.1 m larger than the cell on every side.
fn plate() -> TriMesh {
    TriMesh::rectangle_z(-0.1, CELL_M + 0.1, -0.1, CELL_M + 0.1, 0.0).unwrap()
}

/// The domain (LIGGGHTS' box) \[m\].
fn domain() -> (Vec3, Vec3) {
    (
        Vec3::new(-0.2, -0.2, -0.2),
        Vec3::new(CELL_M + 0.2, CELL_M + 0.2, 3.0),
    )
}

/// The steady-window result of one run: μw,eff = mean(−Fx) / mean(−Fz) over the window's
/// blocks, and the normal load \[N\].
struct Slide {
    mu: f64,
    fz_n: f64,
    /// μ of each block over the whole slide (for the printed trend).
    mu_blocks: Vec<f64>,
    /// Least-squares slope of the blocks' μ over the averaging window and its standard error
    /// \[1/m\] (printed as a steadiness check).
    trend_per_m: (f64, f64),
    wall_s: f64,
}

fn steady(case: &Case, blocks: &[[f64; 3]], wall_s: f64) -> Slide {
    assert_eq!(blocks.len(), case.blocks, "force blocks");
    let w = &blocks[case.steady_from_block..];
    let fx = w.iter().map(|f| -f[0]).sum::<f64>() / w.len() as f64;
    let fz = w.iter().map(|f| -f[2]).sum::<f64>() / w.len() as f64;
    let mu_blocks: Vec<f64> = blocks.iter().map(|f| f[0] / f[2]).collect();
    let pts: Vec<(f64, f64)> = (case.steady_from_block..case.blocks)
        .map(|k| (case.slide_at_block_end(k), mu_blocks[k]))
        .collect();
    Slide {
        mu: fx / fz,
        fz_n: fz,
        mu_blocks,
        trend_per_m: slope(&pts),
        wall_s,
    }
}

/// This engine on one fill with contact law `model` for every pair.
fn run_ours(case: &Case, atoms: &[DataAtom], model: ContactModel) -> Slide {
    let t0 = std::time::Instant::now();
    let mut t = MaterialTable::new();
    let coal = t.add_material(case.coal()).unwrap();
    let mut lid_m = case.coal();
    lid_m.name = "lid".into();
    lid_m.density_kg_m3 *= LID_DENSITY_FACTOR;
    let lid = t.add_material(lid_m).unwrap();
    let steel = t.add_material(Material::steel()).unwrap();
    let mut ring_m = Material::steel();
    ring_m.name = "side walls".into();
    let ring = t.add_material(ring_m).unwrap();
    let i = |e, mu_s, mu_r| Interaction::new(e, mu_s, mu_r).with_model(model);
    for (a, b) in [(coal, coal), (coal, lid), (lid, lid)] {
        t.set_interaction(a, b, i(E_COAL_COAL, case.mu_s_coal_coal, case.mu_r))
            .unwrap();
    }
    for p in [coal, lid] {
        t.set_interaction(p, steel, i(E_COAL_STEEL, case.mu_s_coal_steel, case.mu_r))
            .unwrap();
        t.set_interaction(p, ring, i(E_COAL_STEEL, 0.0, 0.0))
            .unwrap();
    }
    for (a, b) in [(steel, steel), (steel, ring), (ring, ring)] {
        t.set_interaction(a, b, i(0.5, 0.0, 0.0)).unwrap();
    }
    let (lo, hi) = domain();
    let mut w = World::new(WorldConfig::new(lo, hi, case.dt), t).unwrap();
    w.set_num_threads(1).unwrap();
    for (p, n) in [
        (Vec3::zeros(), Vec3::x()),
        (Vec3::new(CELL_M, 0.0, 0.0), -Vec3::x()),
        (Vec3::zeros(), Vec3::y()),
        (Vec3::new(0.0, CELL_M, 0.0), -Vec3::y()),
    ] {
        w.add_plane(p, n, ring).unwrap();
    }
    let floor = w.add_mesh(plate(), steel).unwrap();
    for a in atoms {
        let m = if a.atom_type == 1 { coal } else { lid };
        w.add_sphere(a.x, a.v, Vec3::zeros(), a.radius, m).unwrap();
    }
    w.run(case.settle_steps);
    // the plate starts to slide (LIGGGHTS re-defines the mesh, which drops its history)
    w.reset_wall_contact_history(floor).unwrap();
    w.set_conveyor_velocity(floor, Vec3::new(case.v_slide_m_s, 0.0, 0.0))
        .unwrap();
    let mut blocks = vec![];
    for _ in 0..case.blocks {
        w.start_wall_force_average(floor).unwrap();
        w.run(case.block_steps);
        let f = w.wall_force_average(floor).unwrap().force_n;
        blocks.push([f.x, f.y, f.z]);
    }
    assert_eq!(w.contact_stats().lost_count, 0, "particles left the domain");
    steady(case, &blocks, t0.elapsed().as_secs_f64())
}

/// LIGGGHTS 3.8 on the same fill.
fn run_liggghts(case: &Case, atoms: &[DataAtom]) -> Slide {
    let (lo, hi) = domain();
    let steel = Material::steel();
    let f = |x: f64| format!("{x:?}");
    let vars = [
        ("LX", f(CELL_M)),
        ("LY", f(CELL_M)),
        ("DT", f(case.dt)),
        ("NSETTLE", case.settle_steps.to_string()),
        (
            "NSLIDE",
            (case.blocks as u64 * case.block_steps).to_string(),
        ),
        ("NBLOCK", case.block_steps.to_string()),
        ("VSLIDE", f(case.v_slide_m_s)),
        ("ECOAL", f(case.coal().youngs_modulus_pa())),
        ("NUCOAL", f(NU_COAL)),
        ("ESTEEL", f(steel.youngs_modulus_pa())),
        ("NUSTEEL", f(steel.poisson_ratio)),
        ("ECC", f(E_COAL_COAL)),
        ("ECS", f(E_COAL_STEEL)),
        ("MUCC", f(case.mu_s_coal_coal)),
        ("MUCS", f(case.mu_s_coal_steel)),
        ("MURCC", f(case.mu_r)),
        ("MURCS", f(case.mu_r)),
    ];
    let files = [
        ("wall_friction.data", liggghts::data_file(lo, hi, 4, atoms)),
        ("floor.stl", liggghts::stl_ascii("floor", &plate())),
    ];
    let run = liggghts::run_deck(
        "val_wall_friction.in",
        &files,
        &vars,
        &format!("WALL_FRICTION done N={}", atoms.len()),
    );
    let blocks: Vec<[f64; 3]> = liggghts::ave_time_rows(&run.read("wall_force.txt"))
        .into_iter()
        .map(|(_, v)| [v[0], v[1], v[2]])
        .collect();
    steady(case, &blocks, run.wall_s)
}

fn deg(mu: f64) -> f64 {
    mu.atan().to_degrees()
}

fn print_runs(label: &str, case: &Case, runs: &[Slide]) {
    for (s, r) in SEEDS.iter().zip(runs) {
        let trend: Vec<String> = (0..case.blocks)
            .step_by(5)
            .map(|k| format!("{:.2} m {:.3}", case.slide_at_block_end(k), r.mu_blocks[k]))
            .collect();
        eprintln!(
            "  {label} fill {s}: μw,eff {:.4} (φw {:.2}°), window trend {:+.3} ± {:.3} per 0.1 m, \
             Fz {:.0} N, {:.0} s wall; by slide: {}",
            r.mu,
            deg(r.mu),
            0.1 * r.trend_per_m.0,
            0.1 * r.trend_per_m.1,
            r.fz_n,
            r.wall_s,
            trend.join(", ")
        );
    }
}

/// μw,eff statistics over the fills.
fn mu_of(runs: &[Slide]) -> Replicates {
    Replicates::of(&runs.iter().map(|r| r.mu).collect::<Vec<_>>())
}

/// Physics, independent of LIGGGHTS: the plate is flat and every plate contact's tangential
/// force is capped at μs × its normal force (Coulomb); rolling resistance acts as a torque on
/// the particle, never as a force on the plate. So −Fx ≤ μs·(−Fz) in every step, up to
/// normal damping at contacts that are opening, which averages out. Margin: the one-sided
/// 95 % t of the fill-to-fill SE (the bound fails only if the mean lies significantly above
/// μs).
fn assert_below_coulomb(label: &str, r: &Replicates, mu_s: f64) {
    let margin = t975(r.n as f64 - 1.0) * r.se;
    assert!(
        r.mean <= mu_s + margin,
        "{label}: μw,eff {:.4} ± {:.4} above the Coulomb limit μs {mu_s} + {margin:.4}",
        r.mean,
        r.se
    );
}

fn row(label: &str, r: &Replicates) {
    eprintln!(
        "  {label:<34} {:.4} ± {:.4} (SD {:.4}, {} fills)   φw {:.2}° ± {:.2}°",
        r.mean,
        r.se,
        r.sd,
        r.n,
        deg(r.mean),
        (r.se / (1.0 + r.mean * r.mean)).to_degrees()
    );
}

#[test]
#[ignore = "slow: ≈ 18 min on one core (3 fills × 1.0e6 steps of 486 spheres in each engine and with the product's rolling law; wall friction vs LIGGGHTS)"]
fn wall_friction_on_steel_matches_liggghts() {
    let case = Case::calibrated(V_SLIDE_M_S);
    eprintln!(
        "wall test: {} coal + {} lid spheres R {:.3}–{:.3} m, μs coal–coal {} coal–steel {}, μr {}, \
         Δt {:.4e} s, plate {} m/s over {} m, averaging window {}–{} m in {} blocks",
        N_COAL,
        N_LID,
        case.r_min,
        case.r_max,
        case.mu_s_coal_coal,
        case.mu_s_coal_steel,
        case.mu_r,
        case.dt,
        case.v_slide_m_s,
        SLIDE_M,
        STEADY_FROM_M,
        SLIDE_M,
        STEADY_BLOCKS
    );
    let fills: Vec<Vec<DataAtom>> = SEEDS.iter().map(|&s| fill(&case, s)).collect();
    let ours: Vec<Slide> = fills
        .iter()
        .map(|a| run_ours(&case, a, peer_law()))
        .collect();
    print_runs("ours (LIGGGHTS' rolling law)", &case, &ours);
    let product: Vec<Slide> = fills
        .iter()
        .map(|a| run_ours(&case, a, ContactModel::default()))
        .collect();
    print_runs("ours (product's rolling law)", &case, &product);
    let o = mu_of(&ours);
    let p = mu_of(&product);

    let mu_s = case.mu_s_coal_steel;
    assert_below_coulomb("ours (LIGGGHTS' rolling law)", &o, mu_s);
    assert_below_coulomb("ours (product's rolling law)", &p, mu_s);

    let sigma_pa = ours[0].fz_n / (CELL_M * CELL_M);
    eprintln!(
        "wall friction on steel, μw,eff = −Fx/−Fz on the plate (φw = atan μw,eff); σn {:.1} kPa, \
         inertial number v·√(ρp/σn) {:.1e}:",
        sigma_pa / 1e3,
        case.v_slide_m_s * (case.rho_coal / sigma_pa).sqrt()
    );
    row("ours, LIGGGHTS' rolling law", &o);
    let theirs = if liggghts::available() {
        let l: Vec<Slide> = fills.iter().map(|a| run_liggghts(&case, a)).collect();
        print_runs("LIGGGHTS 3.8", &case, &l);
        Some(mu_of(&l))
    } else {
        None
    };
    if let Some(l) = &theirs {
        row("LIGGGHTS 3.8", l);
    }
    row("ours, product's rolling law (EDEM)", &p);
    eprintln!(
        "  {:<34} {mu_s:.4}                             φw {:.2}°",
        "Coulomb limit μs coal–steel",
        deg(mu_s)
    );
    eprintln!(
        "  {:<34} {:.4}                             φw 46° (SPEC §2; `feeder lab` spheres: 18.7 ± 1.3°)",
        "coal lab (Jenike), tan φw",
        46f64.to_radians().tan()
    );
    let Some(l) = theirs else {
        liggghts::skip_notice("wall_friction_on_steel_matches_liggghts");
        return;
    };
    assert_below_coulomb("LIGGGHTS", &l, mu_s);
    // Tolerance from the measured scatter: Welch's t at 95 % on the fill-to-fill SEs of both
    // engines (no assumed figure).
    let (d, tol, dof) = welch_95(&o, &l);
    eprintln!(
        "  ours − LIGGGHTS: Δμ {d:+.4} (Δφw {:+.2}°), tolerance ± {tol:.4} (Welch 95 %, ν {dof:.1}); \
         ours − lab tan 46°: {:+.4}",
        deg(o.mean) - deg(l.mean),
        o.mean - 46f64.to_radians().tan()
    );
    assert!(
        d.abs() <= tol,
        "ours {:.4} ± {:.4} vs LIGGGHTS {:.4} ± {:.4}: |Δ| {:.4} > {tol:.4}",
        o.mean,
        o.se,
        l.mean,
        l.se,
        d.abs()
    );
}

/// The plate speed of the comparison is slow enough for μw,eff not to depend on it: this
/// engine (LIGGGHTS' rolling law) on the same fills at half the speed, over the same slide
/// distance, agrees within the fill-to-fill scatter (Welch's t at 95 % on the measured SEs).
#[test]
#[ignore = "slow: ≈ 17 min on one core (3 fills at two plate speeds, this engine only; rate check of the wall test)"]
fn wall_friction_does_not_depend_on_the_plate_speed() {
    let fast = Case::calibrated(V_SLIDE_M_S);
    let slow = Case::calibrated(0.5 * V_SLIDE_M_S);
    let fills: Vec<Vec<DataAtom>> = SEEDS.iter().map(|&s| fill(&fast, s)).collect();
    let at = |case: &Case| -> Vec<Slide> {
        fills
            .iter()
            .map(|a| run_ours(case, a, peer_law()))
            .collect()
    };
    let (f, s) = (at(&fast), at(&slow));
    print_runs(&format!("ours at {} m/s", fast.v_slide_m_s), &fast, &f);
    print_runs(&format!("ours at {} m/s", slow.v_slide_m_s), &slow, &s);
    let rf = mu_of(&f);
    let rs = mu_of(&s);
    row(&format!("ours at {} m/s", fast.v_slide_m_s), &rf);
    row(&format!("ours at {} m/s", slow.v_slide_m_s), &rs);
    let (d, tol, dof) = welch_95(&rf, &rs);
    eprintln!("  fast − slow: Δμ {d:+.4}, tolerance ± {tol:.4} (Welch 95 %, ν {dof:.1})");
    assert!(
        d.abs() <= tol,
        "μw,eff depends on the plate speed: {:.4} ± {:.4} at {} m/s vs {:.4} ± {:.4} at {} m/s",
        rf.mean,
        rf.se,
        fast.v_slide_m_s,
        rs.mean,
        rs.se,
        slow.v_slide_m_s
    );
}
