//! Criterion benchmark: a 30 s DOL start of the full-hopper feeder (target ≥ 1000× real
//! time, i.e. < 30 ms per run).
use criterion::{Criterion, criterion_group, criterion_main};
use drivetrain::{DriveParams, LoadSpec, simulate_start};

fn start_30s(c: &mut Criterion) {
    let mut p = DriveParams::default();
    p.resolve().expect("fit");
    let load = LoadSpec::full_hopper();
    c.bench_function("dol_start_30s_full_hopper", |b| {
        b.iter(|| simulate_start(&p, &load, 30.0, 0.02).expect("run"))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = start_30s
}
criterion_main!(benches);
