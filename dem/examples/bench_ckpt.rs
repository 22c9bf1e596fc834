//! Profiling helper: the shared deck's settled bed from a checkpoint, so a profiler (e.g.
//! `valgrind --tool=callgrind`) sees only bed steps.
//! Usage: cargo run --release -p dem --example bench_ckpt -- CKPT THREADS STEPS [NX NY NZ]
//! (when CKPT does not exist: builds the deck, runs 3000 settle steps and writes it).
use std::time::Instant;

use dem::{ContactModel, Interaction, Material, MaterialTable, Vec3, World, WorldConfig};
use rand::{Rng, SeedableRng};

fn deck(nx: usize, ny: usize, nz: usize) -> World {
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
    w
}

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let path = std::path::PathBuf::from(&a[0]);
    let th: usize = a[1].parse().unwrap();
    let steps: u64 = a[2].parse().unwrap();
    let dims: Vec<usize> = a[3..].iter().map(|s| s.parse().unwrap()).collect();
    let (nx, ny, nz) = if dims.len() == 3 {
        (dims[0], dims[1], dims[2])
    } else {
        (25, 20, 20)
    };
    let mut w = if path.exists() {
        World::load_checkpoint(&std::fs::read(&path).unwrap()).unwrap()
    } else {
        let mut w = deck(nx, ny, nz);
        w.set_num_threads(2).unwrap();
        w.run(3000);
        std::fs::write(&path, w.save_checkpoint().unwrap()).unwrap();
        w
    };
    w.set_num_threads(th).unwrap();
    let n = w.sphere_count() as f64;
    let r0 = w.contact_stats().rebuilds;
    let t0 = Instant::now();
    w.run(steps);
    let el = t0.elapsed().as_secs_f64();
    let s = w.contact_stats();
    let e = w.energy();
    println!(
        "{steps} steps: {el:.3} s  {:.3e} particle-steps/s  contacts {} rebuilds {} ke {:.6e} mem {:.0} B",
        n * steps as f64 / el,
        s.pair_contacts,
        s.rebuilds - r0,
        e.kinetic_translational_j,
        w.memory_per_sphere_bytes()
    );
    println!("  {:?}", w.timings());
}
