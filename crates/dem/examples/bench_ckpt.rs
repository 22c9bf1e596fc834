//! Profiling helper: the shared deck's settled bed from a checkpoint, so a profiler (e.g.
//! `valgrind --tool=callgrind`) sees only bed steps. The set-up is [`dem::deck::bench_box`].
//! Usage: cargo run --release -p dem --example bench_ckpt -- CKPT THREADS STEPS [NX NY NZ]
//! (when CKPT does not exist: builds the deck, runs 3000 settle steps and writes it).
//! DEM_SIMD=0 runs the baseline build of the hot loops instead of the CPU's AVX2 clone.
use std::time::Instant;

use dem::World;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let path = std::path::PathBuf::from(&a[0]);
    let th: usize = a[1].parse().expect("THREADS");
    let steps: u64 = a[2].parse().expect("STEPS");
    let dims: Vec<usize> = a[3..]
        .iter()
        .map(|s| s.parse().expect("NX NY NZ"))
        .collect();
    let (nx, ny, nz) = if dims.len() == 3 {
        (dims[0], dims[1], dims[2])
    } else {
        (25, 20, 20)
    };
    let mut w = if path.exists() {
        World::load_checkpoint(&std::fs::read(&path).expect("read checkpoint")).expect("checkpoint")
    } else {
        let mut w = dem::deck::bench_box(nx, ny, nz).expect("deck");
        w.set_num_threads(2).expect("threads");
        w.run(3000);
        std::fs::write(&path, w.save_checkpoint().expect("save")).expect("write checkpoint");
        w
    };
    w.set_num_threads(th).expect("threads");
    // DEM_SIMD=0: the baseline build of the hot loops only (same results)
    w.set_simd_dispatch(std::env::var("DEM_SIMD").map_or(true, |v| v != "0"));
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
    println!("{}", w.timings());
    // FNV-1a over the bits of every position and velocity: equal for any thread count
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for (x, v) in w.positions().iter().zip(w.velocities()) {
        for b in x.iter().chain(v.iter()).map(|c| c.to_bits()) {
            hash = (hash ^ b).wrapping_mul(0x0100_0000_01b3);
        }
    }
    println!("  state hash {hash:016x}");
}
