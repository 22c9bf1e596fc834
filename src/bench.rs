//! `feeder bench dem`: the shared LIGGGHTS 3.8 deck `bench_box.in` (a settling bed of
//! monodisperse coal spheres in a steel box) run in our engine and, when installed, in
//! LIGGGHTS itself, back to back, with particle-steps per second, the ratio, the 1 → 2
//! thread speed-up and the memory per particle.
//!
//! The case (deck defaults): spheres R 0.04 m, ρ 1357 kg/m³, G 1e6 Pa, ν 0.2 (E 2.4e6 Pa);
//! steel walls E 2e11 Pa, ν 0.3; every pair e 0.25, μs 0.5, μr 0.3 with LIGGGHTS' CDT rolling
//! (R* lever arm); Hertz–Mindlin with tangential history; lattice 0.1 m, ±6 mm jitter in x
//! and y; dt = 0.15·T_R = 7.637e-4 s; skin 0.01 m; 3000 "settle" + 3000 "bed" steps.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use dem::World;

/// The deck, shipped with the repository (a copy of the shared one).
pub const BENCH_DECK: &str = include_str!("../crates/dem/bench/bench_box.in");

/// Options of `feeder bench dem`.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Particle counts (multiples of 20: NZ = 20 layers).
    pub n: Vec<usize>,
    /// Thread counts (our engine: rayon threads; LIGGGHTS: MPI ranks).
    pub threads: Vec<usize>,
    /// Settle steps.
    pub settle_steps: u64,
    /// Bed steps.
    pub bed_steps: u64,
    /// Run LIGGGHTS too when installed.
    pub peer: bool,
    /// Another deck than the shipped copy.
    pub deck: Option<PathBuf>,
    /// Runs of each case (ours and LIGGGHTS alternately, back to back); the table shows
    /// the medians and the ratio is the median of the back-to-back pair ratios.
    pub repeat: usize,
    /// Print our engine's per-phase time breakdown ([`dem::Timings`]) after each run.
    pub phases: bool,
}

/// One phase's throughput.
#[derive(Debug, Clone, Copy, Default)]
pub struct PhaseRate {
    /// Wall-clock seconds.
    pub wall_s: f64,
    /// Particle-steps per second (wall clock).
    pub rate: f64,
    /// CPU time / (wall × threads), when known.
    pub cpu_frac: Option<f64>,
}

/// Result of one engine run.
#[derive(Debug, Clone, Default)]
pub struct RunResult {
    /// Settle phase.
    pub settle: PhaseRate,
    /// Bed phase.
    pub bed: PhaseRate,
    /// Particle–particle contacts at the end.
    pub contacts: Option<f64>,
    /// Bytes per particle (our arrays).
    pub mem_per_particle: Option<f64>,
    /// Our engine's per-phase times of the settle and bed phases.
    pub timings: Option<[dem::Timings; 2]>,
}

/// NX, NY, NZ of the lattice for N particles: NZ = 20 and NX/NY as close to 5:4 as the
/// divisors allow (10 000 → 25 × 20 × 20, 50 000 → 50 × 50 × 20, as in the deck's notes).
pub fn lattice_dims(n: usize) -> Result<(usize, usize, usize)> {
    if n == 0 || n % 20 != 0 {
        bail!("--n {n}: must be a positive multiple of 20 (20 lattice layers)");
    }
    let nxy = n / 20;
    let mut best = (nxy, 1);
    let mut score = f64::INFINITY;
    for ny in 1..=nxy {
        if nxy % ny == 0 {
            let nx = nxy / ny;
            let s = (nx as f64 / ny as f64 - 1.25).abs();
            if nx >= ny && s < score {
                score = s;
                best = (nx, ny);
            }
        }
    }
    Ok((best.0, best.1, 20))
}

/// The bench deck as a world of our engine ([`dem::deck::bench_box`], the same set-up as
/// the profiling examples of the dem crate).
pub fn bench_world(nx: usize, ny: usize, nz: usize, threads: usize) -> Result<World> {
    let mut w = dem::deck::bench_box(nx, ny, nz)?;
    w.set_num_threads(threads)?;
    Ok(w)
}

/// CPU seconds of this process (self = true) or of its waited-for children, from
/// /proc/self/stat (Linux; None elsewhere). Assumes 100 clock ticks per second.
fn cpu_seconds(children: bool) -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = s.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    // fields after the comm: state is index 0 → utime 11, stime 12, cutime 13, cstime 14
    let (a, b) = if children { (13, 14) } else { (11, 12) };
    let ticks: f64 = f.get(a)?.parse::<f64>().ok()? + f.get(b)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Runs our engine on the deck.
pub fn run_ours(n: usize, threads: usize, settle: u64, bed: u64) -> Result<RunResult> {
    let (nx, ny, nz) = lattice_dims(n)?;
    let mut w = bench_world(nx, ny, nz, threads)?;
    let np = w.sphere_count() as f64;
    let mut res = RunResult::default();
    let mut timings = [dem::Timings::default(); 2];
    for (phase, steps) in [(0, settle), (1, bed)] {
        w.reset_timings();
        let c0 = cpu_seconds(false);
        let t0 = Instant::now();
        w.run(steps);
        let wall = t0.elapsed().as_secs_f64();
        let cpu = match (c0, cpu_seconds(false)) {
            (Some(a), Some(b)) => Some((b - a) / (wall * threads.max(1) as f64)),
            _ => None,
        };
        let pr = PhaseRate {
            wall_s: wall,
            rate: np * steps as f64 / wall,
            cpu_frac: cpu,
        };
        timings[phase] = w.timings();
        if phase == 0 {
            res.settle = pr;
        } else {
            res.bed = pr;
        }
    }
    res.contacts = Some(w.contact_stats().pair_contacts as f64);
    res.mem_per_particle = Some(w.memory_per_sphere_bytes());
    res.timings = Some(timings);
    Ok(res)
}

/// Whether `liggghts` can be started (run in the temp dir: LIGGGHTS writes `log.liggghts`
/// into its working directory).
pub fn liggghts_available() -> bool {
    Command::new("liggghts")
        .current_dir(std::env::temp_dir())
        .arg("-h")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok()
}

/// LIGGGHTS output: the two "Loop time of X on P procs for S steps with N atoms" lines and
/// the contact count (thermo column ncont) at the end of each run.
/// One LIGGGHTS run: (loop seconds, steps, atoms).
pub type LoopLine = (f64, u64, u64);

/// Parses the loop lines and the final contact count.
pub fn parse_liggghts(out: &str) -> Result<(Vec<LoopLine>, Option<f64>)> {
    let mut loops = vec![];
    let mut ncont_col = None;
    let mut last_ncont = None;
    for line in out.lines() {
        let t: Vec<&str> = line.split_whitespace().collect();
        if t.first() == Some(&"Step") {
            ncont_col = t.iter().position(|c| *c == "v_ncont" || *c == "ncont");
        } else if let (Some(c), Some(first)) = (ncont_col, t.first()) {
            if first.parse::<u64>().is_ok() {
                if let Some(v) = t.get(c).and_then(|v| v.parse::<f64>().ok()) {
                    last_ncont = Some(v);
                }
            }
        }
        if line.starts_with("Loop time of") {
            // Loop time of 11.68 on 1 procs for 3000 steps with 10000 atoms
            let x: f64 = t
                .get(3)
                .and_then(|v| v.parse().ok())
                .context("Loop time value")?;
            let steps: u64 = t
                .get(8)
                .and_then(|v| v.parse().ok())
                .context("Loop steps")?;
            let atoms: u64 = t
                .get(11)
                .and_then(|v| v.parse().ok())
                .context("Loop atoms")?;
            loops.push((x, steps, atoms));
            ncont_col = None;
        }
    }
    Ok((loops, last_ncont))
}

/// Runs LIGGGHTS on the deck with `procs` MPI ranks.
pub fn run_liggghts(
    n: usize,
    procs: usize,
    settle: u64,
    bed: u64,
    deck: Option<&Path>,
) -> Result<RunResult> {
    let (nx, ny, nz) = lattice_dims(n)?;
    let dir = std::env::temp_dir().join(format!("feeder-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let text = match deck {
        Some(p) => {
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?
        }
        None => BENCH_DECK.to_string(),
    };
    std::fs::write(dir.join("bench_box.in"), text)?;
    let vars = [
        ("NX", nx.to_string()),
        ("NY", ny.to_string()),
        ("NZ", nz.to_string()),
        ("NSETTLE", settle.to_string()),
        ("NBENCH", bed.to_string()),
    ];
    let mut cmd = if procs > 1 {
        let mut c = Command::new("mpirun");
        c.args([
            "--allow-run-as-root",
            "--oversubscribe",
            "-np",
            &procs.to_string(),
            "liggghts",
        ]);
        c
    } else {
        Command::new("liggghts")
    };
    cmd.current_dir(&dir)
        .args(["-in", "bench_box.in", "-log", "none"]);
    for (k, v) in &vars {
        cmd.args(["-var", k, v]);
    }
    let c0 = cpu_seconds(true);
    let t0 = Instant::now();
    let out = cmd.output().context("starting liggghts")?;
    let wall = t0.elapsed().as_secs_f64();
    let cpu = match (c0, cpu_seconds(true)) {
        (Some(a), Some(b)) => Some((b - a) / (wall * procs as f64)),
        _ => None,
    };
    let _ = std::fs::remove_dir_all(&dir);
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        bail!(
            "liggghts failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        );
    }
    let (loops, ncont) = parse_liggghts(&stdout)?;
    if loops.len() < 2 {
        bail!(
            "liggghts output has {} 'Loop time' lines, expected 2",
            loops.len()
        );
    }
    let mk = |(x, steps, atoms): (f64, u64, u64)| PhaseRate {
        wall_s: x,
        rate: atoms as f64 * steps as f64 / x,
        cpu_frac: cpu,
    };
    Ok(RunResult {
        settle: mk(loops[0]),
        bed: mk(loops[1]),
        contacts: ncont,
        mem_per_particle: None,
        timings: None,
    })
}

/// Median of the values (the mean of the middle two for an even count); `None` if empty.
pub fn median(v: &[f64]) -> Option<f64> {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return None;
    }
    s.sort_by(f64::total_cmp);
    let m = s.len() / 2;
    Some(if s.len() % 2 == 1 {
        s[m]
    } else {
        0.5 * (s[m - 1] + s[m])
    })
}

/// The run of one phase with the median rate and CPU fraction of the repetitions.
fn median_phase(v: &[PhaseRate]) -> PhaseRate {
    let rates: Vec<f64> = v.iter().map(|p| p.rate).collect();
    let walls: Vec<f64> = v.iter().map(|p| p.wall_s).collect();
    let cpus: Vec<f64> = v.iter().filter_map(|p| p.cpu_frac).collect();
    PhaseRate {
        wall_s: median(&walls).unwrap_or(0.0),
        rate: median(&rates).unwrap_or(0.0),
        cpu_frac: median(&cpus),
    }
}

fn pct(x: Option<f64>) -> String {
    x.map(|c| format!("{:>4.0}%", 100.0 * c.min(9.99)))
        .unwrap_or_else(|| "   ?".into())
}

/// What the lines under the table gather from every case of the matrix.
#[derive(Default)]
struct Totals {
    /// Our median rates: (N, threads, settle, bed).
    ours_rates: Vec<(usize, usize, f64, f64)>,
    /// LIGGGHTS' median rates: (N, threads, settle, bed).
    peer_rates: Vec<(usize, usize, f64, f64)>,
    /// The ratios of every 1-thread phase.
    ratios1: Vec<f64>,
    /// Bytes per particle of our engine (the last case that knows it).
    mem: Option<f64>,
    /// The spread of the back-to-back pair ratios of each repeated case.
    spreads: Vec<String>,
}

/// Refuses a bad particle count, thread count or repetition count before anything runs.
fn check_options(opts: &BenchOptions) -> Result<()> {
    for &n in &opts.n {
        lattice_dims(n)?;
    }
    if opts.threads.contains(&0) {
        bail!("--threads: counts must be >= 1");
    }
    if opts.repeat == 0 {
        bail!("--repeat: must be >= 1");
    }
    Ok(())
}

/// Prints the case, whether LIGGGHTS is missing, and the table's head.
fn write_header(opts: &BenchOptions, peer: bool, out: &mut dyn Write) -> Result<()> {
    writeln!(
        out,
        "feeder bench dem: the shared LIGGGHTS deck bench_box.in, the same case in both engines"
    )?;
    writeln!(
        out,
        "case: spheres R 0.04 m, rho 1357, G 1e6 Pa (E 2.4e6), nu 0.2; steel walls E 2e11; e 0.25, mu 0.5, mu_r 0.3 (CDT);"
    )?;
    writeln!(
        out,
        "      dt = 0.15 T_R = 7.637e-4 s, skin 0.01 m, {} settle + {} bed steps",
        opts.settle_steps, opts.bed_steps
    )?;
    if opts.peer && !peer {
        writeln!(
            out,
            "LIGGGHTS not found: `apt-get install -y liggghts openmpi-bin` to compare (docs/dem-engine.md)."
        )?;
    }
    writeln!(
        out,
        "{:>7} {:>3} {:>6} | {:>12} {:>5} | {:>12} {:>5} | {:>6} | {:>7} | contacts ours / LIGGGHTS",
        "N", "thr", "phase", "ours p-st/s", "CPU", "LIGGGHTS", "CPU", "ratio", "CPU-nrm"
    )?;
    Ok(())
}

/// The repetitions of one case (N particles on `th` threads): ours and LIGGGHTS
/// alternately, back to back, with our per-phase times printed after each run under
/// `--phases`. A failed LIGGGHTS run is reported and leaves its side of the pair empty.
fn run_case(
    opts: &BenchOptions,
    n: usize,
    th: usize,
    peer: bool,
    repeat: usize,
    out: &mut dyn Write,
) -> Result<Vec<(RunResult, Option<RunResult>)>> {
    // ours and LIGGGHTS alternately, back to back (the order swapped every other
    // repetition so that a steady drift of the machine's speed cancels)
    let mut runs: Vec<(RunResult, Option<RunResult>)> = vec![];
    for k in 0..repeat {
        let peer_run = |out: &mut dyn Write| -> Result<Option<RunResult>> {
            if !peer {
                return Ok(None);
            }
            match run_liggghts(
                n,
                th,
                opts.settle_steps,
                opts.bed_steps,
                opts.deck.as_deref(),
            ) {
                Ok(r) => Ok(Some(r)),
                Err(e) => {
                    writeln!(out, "LIGGGHTS run failed: {e:#}")?;
                    Ok(None)
                }
            }
        };
        let (o, l) = if k % 2 == 1 {
            let l = peer_run(out)?;
            (run_ours(n, th, opts.settle_steps, opts.bed_steps)?, l)
        } else {
            let o = run_ours(n, th, opts.settle_steps, opts.bed_steps)?;
            (o, peer_run(out)?)
        };
        if opts.phases {
            if let Some(t) = &o.timings {
                for (name, tm) in ["settle", "bed"].iter().zip(t) {
                    writeln!(
                        out,
                        "-- our phases, N {n}, {th} thread(s), {name}{}:\n{tm}",
                        if repeat > 1 {
                            format!(", run {}/{repeat}", k + 1)
                        } else {
                            String::new()
                        }
                    )?;
                }
            }
        }
        runs.push((o, l));
    }
    Ok(runs)
}

/// The back-to-back pair ratios (ours / LIGGGHTS) of one phase over the repetitions.
fn pair_ratios(runs: &[(RunResult, Option<RunResult>)], bed: bool) -> Vec<f64> {
    runs.iter()
        .filter_map(|(o, l)| {
            l.as_ref().map(|l| {
                if bed {
                    o.bed.rate / l.bed.rate
                } else {
                    o.settle.rate / l.settle.rate
                }
            })
        })
        .collect()
}

/// The median runs of one case: ours, and LIGGGHTS' when any of its runs succeeded.
fn median_runs(runs: &[(RunResult, Option<RunResult>)]) -> (RunResult, Option<RunResult>) {
    let ours = RunResult {
        settle: median_phase(&runs.iter().map(|r| r.0.settle).collect::<Vec<_>>()),
        bed: median_phase(&runs.iter().map(|r| r.0.bed).collect::<Vec<_>>()),
        contacts: runs[0].0.contacts,
        mem_per_particle: runs[0].0.mem_per_particle,
        timings: None,
    };
    let ligs: Vec<&RunResult> = runs.iter().filter_map(|r| r.1.as_ref()).collect();
    let lig = (!ligs.is_empty()).then(|| RunResult {
        settle: median_phase(&ligs.iter().map(|r| r.settle).collect::<Vec<_>>()),
        bed: median_phase(&ligs.iter().map(|r| r.bed).collect::<Vec<_>>()),
        contacts: ligs[0].contacts,
        mem_per_particle: None,
        timings: None,
    });
    (ours, lig)
}

/// The median, min and max of a case's pair ratios.
fn spread_text(v: &[f64]) -> String {
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(0.0, f64::max);
    format!(
        "median {:.2}x (min {lo:.2}x, max {hi:.2}x)",
        median(v).unwrap_or(f64::NAN)
    )
}

/// The contacts column of the bed row: ours / LIGGGHTS' at the end of the run.
fn contacts_text(ours: &RunResult, lig: Option<&RunResult>) -> String {
    format!(
        "{} / {}",
        ours.contacts.map(|c| format!("{c:.0}")).unwrap_or_default(),
        lig.and_then(|l| l.contacts)
            .map(|c| format!("{c:.0}"))
            .unwrap_or_else(|| "-".into())
    )
}

/// The ratio of particle-steps per CPU-second, ours / LIGGGHTS': fair when the machine is
/// shared.
fn cpu_normalised_ratio(o: PhaseRate, l: Option<PhaseRate>) -> String {
    match (l, o.cpu_frac, l.and_then(|l| l.cpu_frac)) {
        (Some(l), Some(co), Some(cl)) if co > 0.0 && cl > 0.0 => {
            format!("{:.2}x", (o.rate / co) / (l.rate / cl))
        }
        _ => "-".into(),
    }
}

/// Prints the settle and bed rows of one case from the median runs and gathers its rates,
/// ratios, memory and spread into `totals`.
fn report_case(
    n: usize,
    th: usize,
    repeat: usize,
    runs: &[(RunResult, Option<RunResult>)],
    totals: &mut Totals,
    out: &mut dyn Write,
) -> Result<()> {
    let (rs, rb) = (pair_ratios(runs, false), pair_ratios(runs, true));
    let (ours, lig) = median_runs(runs);
    if repeat > 1 && !rs.is_empty() {
        totals.spreads.push(format!(
            "N {n}, {th} thread(s), {} back-to-back pairs: settle {}, bed {}",
            rs.len(),
            spread_text(&rs),
            spread_text(&rb)
        ));
    }
    totals.mem = ours.mem_per_particle.or(totals.mem);
    totals
        .ours_rates
        .push((n, th, ours.settle.rate, ours.bed.rate));
    if let Some(l) = &lig {
        totals.peer_rates.push((n, th, l.settle.rate, l.bed.rate));
    }
    for (name, o, l, pr) in [
        ("settle", ours.settle, lig.as_ref().map(|l| l.settle), &rs),
        ("bed", ours.bed, lig.as_ref().map(|l| l.bed), &rb),
    ] {
        // the median of the back-to-back pair ratios (one run: that pair's ratio)
        let ratio = l.and(median(pr));
        if th == 1 {
            if let Some(r) = ratio {
                totals.ratios1.push(r);
            }
        }
        let contacts = if name == "bed" {
            contacts_text(&ours, lig.as_ref())
        } else {
            String::new()
        };
        writeln!(
            out,
            "{:>7} {:>3} {:>6} | {:>12.3e} {} | {:>12} {} | {:>6} | {:>7} | {}",
            n,
            th,
            name,
            o.rate,
            pct(o.cpu_frac),
            l.map(|l| format!("{:.3e}", l.rate))
                .unwrap_or_else(|| "-".into()),
            if l.is_some() {
                pct(l.and_then(|l| l.cpu_frac))
            } else {
                "     ".into()
            },
            ratio
                .map(|r| format!("{r:.2}x"))
                .unwrap_or_else(|| "-".into()),
            cpu_normalised_ratio(o, l),
            contacts
        )?;
    }
    Ok(())
}

/// The 1 → 2 thread speed-up of each N run on both thread counts.
fn speedup_lines(v: &[(usize, usize, f64, f64)]) -> Vec<String> {
    let mut s = vec![];
    for &(n, th, a, b) in v {
        if th == 2 {
            if let Some(&(_, _, a1, b1)) = v.iter().find(|e| e.0 == n && e.1 == 1) {
                s.push(format!("N {n}: settle {:.2}x, bed {:.2}x", a / a1, b / b1));
            }
        }
    }
    s
}

/// Prints the lines under the table: the ratio spreads, the speed-ups, the memory per
/// particle, the 1-thread target, the notes on CPU% and the reference figures.
fn write_summary(totals: &Totals, repeat: usize, out: &mut dyn Write) -> Result<()> {
    if !totals.spreads.is_empty() {
        writeln!(
            out,
            "ratio = median of the back-to-back pair ratios (rates in the table: medians of {repeat} runs):"
        )?;
        for s in &totals.spreads {
            writeln!(out, "  {s}")?;
        }
    }
    for (who, v) in [
        ("ours", &totals.ours_rates),
        ("LIGGGHTS", &totals.peer_rates),
    ] {
        for line in speedup_lines(v) {
            writeln!(out, "speed-up 1 -> 2 threads ({who}): {line}")?;
        }
    }
    if let Some(m) = totals.mem {
        writeln!(
            out,
            "memory per particle (ours, particle + neighbour-list + wall-contact arrays): {m:.0} bytes"
        )?;
    }
    if !totals.ratios1.is_empty() {
        let worst = totals.ratios1.iter().copied().fold(f64::INFINITY, f64::min);
        writeln!(
            out,
            "target >= 1.5x LIGGGHTS on 1 thread: worst phase {worst:.2}x -> {}",
            if worst >= 1.5 { "met" } else { "NOT met" }
        )?;
    }
    writeln!(
        out,
        "CPU% = CPU time / (wall x threads); below ~95% other processes shared the cores. CPU-nrm = ratio of\n particle-steps per CPU-second (fairer on a shared machine); compare only rows run back to back.\n With 2+ threads both engines keep idle threads spinning between parallel parts (MPI polling; our\n pool's team loop), so CPU% counts that waiting too: --phases shows our threads' busy share."
    )?;
    writeln!(
        out,
        "reference (RESULTS.md, LIGGGHTS 3.8 on a free machine): 10k 1 core 4.09e6 / 4.57e6, 2 cores 7.98e6 / 8.5e6; 50k 1 core 3.46e6 / 3.98e6, 2 cores 6.76e6 / 7.92e6"
    )?;
    Ok(())
}

/// Runs the benchmark matrix and prints the table.
pub fn run(opts: &BenchOptions, out: &mut dyn Write) -> Result<()> {
    check_options(opts)?;
    let peer = opts.peer && liggghts_available();
    write_header(opts, peer, out)?;
    let repeat = opts.repeat.max(1);
    let mut totals = Totals::default();
    for &n in &opts.n {
        for &th in &opts.threads {
            let runs = run_case(opts, n, th, peer, repeat, out)?;
            report_case(n, th, repeat, &runs, &mut totals, out)?;
        }
    }
    write_summary(&totals, repeat, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lattice_dims_match_the_deck() {
        assert_eq!(lattice_dims(10_000).unwrap(), (25, 20, 20));
        assert_eq!(lattice_dims(50_000).unwrap(), (50, 50, 20));
        assert!(lattice_dims(10_001).is_err());
    }

    #[test]
    fn parses_liggghts_loop_lines() {
        let s = "Step Atoms KinEng rke ncont CPU \n  0 10000 0 0 0 0 \n 3000 10000 1.2 0.1 25000 11.6 \nLoop time of 11.6865 on 1 procs for 3000 steps with 10000 atoms, finish time x\nStep Atoms KinEng c_rke v_ncont CPU \n 6000 10000 1.2 0.1 26500.5 9.7 \nLoop time of 9.70486 on 1 procs for 3000 steps with 10000 atoms\n";
        let (l, c) = parse_liggghts(s).unwrap();
        assert_eq!(l.len(), 2);
        assert_eq!(l[0], (11.6865, 3000, 10000));
        assert_eq!(c, Some(26500.5));
    }

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }

    #[test]
    fn bench_world_has_the_deck_time_step() {
        let w = bench_world(5, 4, 2, 1).unwrap();
        assert_eq!(w.sphere_count(), 40);
        assert!((w.time_step_s() - 7.637e-4).abs() < 1e-7);
        assert!(w.check_time_step().is_empty());
    }
}
