//! The shared LIGGGHTS deck `bench_box.in` in this engine (for profiling; the user-facing
//! benchmark with the LIGGGHTS comparison is `feeder bench dem`). The set-up is
//! [`dem::deck::bench_box`].
//! Usage: cargo run --release -p dem --example bench_box -- NX NY NZ THREADS [STEPS]
use std::time::Instant;

fn main() {
    let a: Vec<usize> = std::env::args()
        .skip(1)
        .map(|s| s.parse().expect("arguments: NX NY NZ THREADS [STEPS]"))
        .collect();
    let (nx, ny, nz, th) = (a[0], a[1], a[2], a[3]);
    let steps = a.get(4).copied().unwrap_or(3000) as u64;
    let mut w = dem::deck::bench_box(nx, ny, nz).expect("deck");
    w.set_num_threads(th).expect("threads");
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
        println!("{}", w.timings());
        w.reset_timings();
    }
}
