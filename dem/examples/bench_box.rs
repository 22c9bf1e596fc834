//! The shared LIGGGHTS deck `bench_box.in` in this engine (for profiling; the user-facing
//! benchmark with the LIGGGHTS comparison is `feeder bench dem`).
//! Usage: cargo run --release -p dem --example bench_box -- NX NY NZ THREADS [STEPS]
use std::time::Instant;

use dem::{ContactModel, Interaction, Material, MaterialTable, Vec3, World, WorldConfig};
use rand::{Rng, SeedableRng};

fn main() {
    let a: Vec<usize> = std::env::args()
        .skip(1)
        .map(|s| s.parse().unwrap())
        .collect();
    let (nx, ny, nz, th) = (a[0], a[1], a[2], a[3]);
    let steps = a.get(4).copied().unwrap_or(3000) as u64;
    let r = 0.04;
    let mut t = MaterialTable::new();
    let coal = t
        .add_material(Material::new("coal", 0.2, 1e6, 1357.0))
        .unwrap();
    let steel = t
        .add_material(Material::new("steel", 0.3, 2e11 / 2.6, 7850.0))
        .unwrap();
    for (p, q) in [(coal, coal), (coal, steel), (steel, steel)] {
        t.set_interaction(
            p,
            q,
            Interaction::new(0.25, 0.5, 0.3).with_model(ContactModel::liggghts_cdt()),
        )
        .unwrap();
    }
    let dt = 0.15 * t.material(coal).unwrap().rayleigh_time_s(r);
    let (lx, ly, hf) = (nx as f64 * 0.1, ny as f64 * 0.1, nz as f64 * 0.1);
    let cfg = WorldConfig::new(
        Vec3::new(-0.05, -0.05, -0.05),
        Vec3::new(lx + 0.05, ly + 0.05, hf + 0.5),
        dt,
    );
    let mut w = World::new(cfg, t).unwrap();
    w.set_num_threads(th).unwrap();
    w.add_box_planes(Vec3::zeros(), Vec3::new(lx, ly, hf + 0.5), steel, false)
        .unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(15485863);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let x = Vec3::new(
                    (i as f64 + 0.5) * 0.1 + rng.random_range(-0.006..0.006),
                    (j as f64 + 0.5) * 0.1 + rng.random_range(-0.006..0.006),
                    (k as f64 + 0.5) * 0.1,
                );
                w.add_sphere(x, Vec3::zeros(), Vec3::zeros(), r, coal)
                    .unwrap();
            }
        }
    }
    let n = w.sphere_count() as f64;
    for phase in ["settle", "bed"] {
        let t0 = Instant::now();
        w.run(steps);
        let el = t0.elapsed().as_secs_f64();
        let s = w.contact_stats();
        println!(
            "{phase}: {:.3} s  {:.3e} particle-steps/s  contacts {} (wall {}) rebuilds {} ke {:.3e} mem/particle {:.0} B",
            el,
            n * steps as f64 / el,
            s.pair_contacts,
            s.wall_contacts,
            s.rebuilds,
            w.energy().kinetic_translational_j,
            w.memory_per_sphere_bytes()
        );
        println!("  {:?}", w.timings());
    }
}
