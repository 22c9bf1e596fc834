//! Repeat the 30 s full-hopper start `N` times (default 20), for CPU-time measurement with
//! `time` on a busy machine: `time cargo run --release -p drivetrain --example cpu_time`.
use drivetrain::{DriveParams, LoadSpec, simulate_start};

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let mut p = DriveParams::default();
    p.resolve().expect("fit");
    let mut i_sum = 0.0;
    for _ in 0..n {
        let s = simulate_start(&p, &LoadSpec::full_hopper(), 30.0, 0.02).expect("run");
        i_sum += s.last().map(|o| o.i_rms_a).unwrap_or(0.0);
    }
    println!("{n} runs, mean final current {:.2} A", i_sum / n as f64);
}
