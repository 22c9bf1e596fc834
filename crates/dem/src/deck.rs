//! The shared LIGGGHTS 3.8 benchmark deck `bench/bench_box.in` as a world of this engine:
//! the one set-up used by `feeder bench dem` and the profiling examples.
//!
//! The case (deck defaults): monodisperse coal spheres R 0.04 m, ρ 1357 kg/m³, G 1e6 Pa,
//! ν 0.2; steel walls (G = E/2.6 with E 2e11 Pa, ν 0.3, ρ 7850 kg/m³); every pair e 0.25,
//! μs 0.5, μr 0.3 with LIGGGHTS' CDT rolling ([`ContactModel::liggghts_cdt`]); lattice
//! spacing 0.1 m with ±6 mm jitter in x and y (seed 15485863); Δt = 0.15·T_R; skin 0.01 m;
//! an open-top steel box `[0, NX·0.1] × [0, NY·0.1] × [0, NZ·0.1 + 0.5]` m.

use rand::{Rng, SeedableRng};

use crate::{ContactModel, Error, Interaction, Material, MaterialTable, Vec3, World, WorldConfig};

/// Sphere radius of the deck \[m\].
pub const BENCH_RADIUS_M: f64 = 0.04;
/// Lattice spacing of the deck \[m\].
pub const BENCH_SPACING_M: f64 = 0.1;

/// The deck with NX × NY × NZ spheres on the jittered lattice, at rest (single-threaded
/// until [`World::set_num_threads`] is called).
pub fn bench_box(nx: usize, ny: usize, nz: usize) -> Result<World, Error> {
    let r = BENCH_RADIUS_M;
    let s = BENCH_SPACING_M;
    let mut t = MaterialTable::new();
    let coal = t.add_material(Material::new("coal", 0.2, 1e6, 1357.0))?;
    // E 2e11 Pa, ν 0.3 → G = E / (2 (1 + ν)) = E / 2.6
    let steel = t.add_material(Material::new("steel", 0.3, 2e11 / 2.6, 7850.0))?;
    for (p, q) in [(coal, coal), (coal, steel), (steel, steel)] {
        t.set_interaction(
            p,
            q,
            Interaction::new(0.25, 0.5, 0.3).with_model(ContactModel::liggghts_cdt()),
        )?;
    }
    let dt = 0.15 * t.material(coal)?.rayleigh_time_s(r);
    let (lx, ly, hf) = (nx as f64 * s, ny as f64 * s, nz as f64 * s);
    let cfg = WorldConfig::new(
        Vec3::new(-0.05, -0.05, -0.05),
        Vec3::new(lx + 0.05, ly + 0.05, hf + 0.5),
        dt,
    );
    let mut w = World::new(cfg, t)?;
    w.add_box_planes(Vec3::zeros(), Vec3::new(lx, ly, hf + 0.5), steel, false)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(15_485_863);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let x = Vec3::new(
                    (i as f64 + 0.5) * s + rng.random_range(-0.006..0.006),
                    (j as f64 + 0.5) * s + rng.random_range(-0.006..0.006),
                    (k as f64 + 0.5) * s,
                );
                w.add_sphere(x, Vec3::zeros(), Vec3::zeros(), r, coal)?;
            }
        }
    }
    Ok(w)
}
