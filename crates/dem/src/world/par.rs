//! Thread-affine work split: the particles are cut into one contiguous range per thread of
//! the pool (balanced by an estimate of the work), and every per-step phase (drift, pair
//! kernel, gather and kick, neighbour search) runs range t as one task ([`each_part`]): the
//! calling thread takes range 0 and an idle thread steals range 1, so in practice each
//! thread keeps working on the same particles, pairs and histories from phase to phase and
//! step to step (they stay in its core's cache; only the range boundaries are shared),
//! where fine-grained work stealing hands each chunk to either core each phase.
//!
//! The split never changes a result: every per-particle sum runs in pair-list order
//! whatever the range, and the pair law of one lane does not depend on the other lanes of
//! its block, so results are bit-identical for any number of threads.

use std::sync::atomic::AtomicUsize;
use std::sync::atomic::Ordering::{AcqRel, Acquire, Release};

/// Longest a thread done with its part of an [`each_part`] call spins for the others \[s\].
const SPIN_S: f64 = 2e-4;

thread_local! {
    /// Whether this thread runs a [`with_team`] loop.
    static IN_TEAM: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `f` on the calling thread while the pool's other threads stay awake: each of them
/// runs a loop that takes and runs pending work of the pool (the parts of [`each_part`]
/// and the rebuild's parallel iterators) and spins in between, until `f` returns. A pool
/// thread that falls asleep (rayon parks idle threads after a few microseconds; on a
/// virtual machine an idle vCPU halts) takes tens to hundreds of microseconds to wake, far
/// longer than a step's phases on 10k particles, so without this the calling thread often
/// ran the other part itself. Like MPI's busy polling, this keeps the cores busy for the
/// whole run; a loop without work for [`IDLE_SPIN_S`] polls with 0.1 ms sleeps instead.
/// A loop that lands on the calling thread, or on a thread already in a loop, ends at
/// once (so it never blocks `f`).
pub(crate) fn with_team<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    use std::sync::atomic::AtomicBool;
    let nt = threads();
    if nt == 1 || rayon::current_thread_index().is_none() {
        return f();
    }
    let stop = AtomicBool::new(false);
    let me = rayon::current_thread_index();
    rayon::scope(|s| {
        let stop = &stop;
        for _ in 1..nt {
            s.spawn(move |_| {
                if rayon::current_thread_index() == me || IN_TEAM.with(|c| c.get()) {
                    return;
                }
                IN_TEAM.with(|c| c.set(true));
                let mut idle = 0u32;
                let mut idle_since = std::time::Instant::now();
                while !stop.load(Acquire) {
                    match rayon::yield_now() {
                        Some(rayon::Yield::Executed) => idle = 0,
                        Some(rayon::Yield::Idle) => {
                            if idle == 0 {
                                idle_since = std::time::Instant::now();
                            }
                            idle = idle.wrapping_add(1);
                            if idle % 16 != 0 {
                                std::hint::spin_loop();
                            } else if idle_since.elapsed().as_secs_f64() < IDLE_SPIN_S {
                                // on a busy machine, let a waiting thread have this core
                                // now and then (returns at once on an idle core)
                                std::thread::yield_now();
                            } else {
                                // nothing to do for a while (a long serial stretch, or the
                                // caller descheduled): poll gently
                                std::thread::sleep(std::time::Duration::from_micros(100));
                            }
                        }
                        None => break,
                    }
                }
                IN_TEAM.with(|c| c.set(false));
            });
        }
        // the loops end when `f` returns or unwinds (else a panic would hang the scope)
        struct StopOnDrop<'a>(&'a AtomicBool);
        impl Drop for StopOnDrop<'_> {
            fn drop(&mut self) {
                self.0.store(true, Release);
            }
        }
        let _stop = StopOnDrop(stop);
        f()
    })
}

/// How long a [`with_team`] loop spins without work before it polls with short sleeps \[s\].
const IDLE_SPIN_S: f64 = 2e-3;

/// Threads of the current rayon pool.
pub(crate) fn threads() -> usize {
    rayon::current_num_threads().max(1)
}

/// What the per-thread-range parts of a phase measured: the [`each_part`] calls of the
/// calling thread since the last [`take_part_stats`], summed into
/// [`super::PhaseTiming::parts`].
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct PartStats {
    /// Wall time inside `each_part` calls \[s\].
    pub par_wall_s: f64,
    /// Sum of the run times of all parts \[s\].
    pub busy_s: f64,
    /// Sum over calls of (longest part − shortest part) \[s\] (imbalance and late starts).
    pub spread_s: f64,
    /// Sum over calls of the delay from the call to the start of the last part to start \[s\].
    pub start_delay_s: f64,
    /// Calls with more than one part.
    pub calls: u64,
    /// Calls in which the calling thread ran more than one part (another thread did not
    /// take its part in time, so the work ran serially).
    pub serialised: u64,
}

impl std::ops::AddAssign for PartStats {
    fn add_assign(&mut self, o: Self) {
        self.par_wall_s += o.par_wall_s;
        self.busy_s += o.busy_s;
        self.spread_s += o.spread_s;
        self.start_delay_s += o.start_delay_s;
        self.calls += o.calls;
        self.serialised += o.serialised;
    }
}

thread_local! {
    static STATS: std::cell::Cell<PartStats> = const {
        std::cell::Cell::new(PartStats {
            par_wall_s: 0.0,
            busy_s: 0.0,
            spread_s: 0.0,
            start_delay_s: 0.0,
            calls: 0,
            serialised: 0,
        })
    };
}

/// The calling thread's [`PartStats`] since the last call (and resets them).
pub(crate) fn take_part_stats() -> PartStats {
    STATS.with(|c| c.replace(PartStats::default()))
}

/// Runs `f(k, parts[k])` for every part and returns the results in part order. The caller
/// runs part 0 and the other parts are offered to the pool's idle threads in order, so with
/// one part per thread each thread normally takes the same part step after step (and keeps
/// its data in cache), while a thread that is busy or descheduled (a shared machine) leaves
/// its part to whichever thread gets to it first instead of stalling the others.
/// Each part's start and run time are added to the calling thread's [`PartStats`].
pub(crate) fn each_part<P: Send, R: Send>(
    parts: Vec<P>,
    f: impl Fn(usize, P) -> R + Sync,
) -> Vec<R> {
    each_part_timed(parts, f).0
}

/// [`each_part`], also returning the run time of each part \[s\] (empty when the parts
/// ran on one thread without timing).
pub(crate) fn each_part_timed<P: Send, R: Send>(
    parts: Vec<P>,
    f: impl Fn(usize, P) -> R + Sync,
) -> (Vec<R>, Vec<f64>) {
    if parts.len() <= 1 || threads() == 1 {
        let t0 = std::time::Instant::now();
        let out: Vec<R> = parts
            .into_iter()
            .enumerate()
            .map(|(k, p)| f(k, p))
            .collect();
        let dt = t0.elapsed().as_secs_f64();
        STATS.with(|c| {
            let mut s = c.get();
            s.par_wall_s += dt;
            s.busy_s += dt;
            c.set(s);
        });
        return (out, vec![]);
    }
    // per part: (result, start offset, run time, thread index)
    type Slot<R> = Option<(R, f64, f64, Option<usize>)>;
    let mut out: Vec<Slot<R>> = parts.iter().map(|_| None).collect();
    let f = &f;
    let t0 = std::time::Instant::now();
    let run = move |k: usize, p: P| {
        let s = std::time::Instant::now();
        let r = f(k, p);
        let e = std::time::Instant::now();
        (
            r,
            (s - t0).as_secs_f64(),
            (e - s).as_secs_f64(),
            rayon::current_thread_index(),
        )
    };
    let run = &run;
    // a thread done with its part waits (spinning, bounded) for the other parts while all
    // of them are running, so that it is awake for the next call instead of asleep in the
    // pool (waking a sleeping thread costs tens of microseconds per call)
    let nparts = parts.len();
    let (started, done) = (AtomicUsize::new(1), AtomicUsize::new(0));
    let wait_others = || {
        done.fetch_add(1, AcqRel);
        let t = std::time::Instant::now();
        let mut k = 0u32;
        while done.load(Acquire) < nparts && started.load(Acquire) == nparts {
            std::hint::spin_loop();
            k = k.wrapping_add(1);
            if k % 64 == 0 && t.elapsed().as_secs_f64() > SPIN_S {
                break;
            }
        }
    };
    let (started, wait_others) = (&started, &wait_others);
    rayon::scope(|s| {
        let mut it = parts.into_iter().zip(out.iter_mut()).enumerate();
        let first = it.next();
        for (k, (p, o)) in it {
            s.spawn(move |_| {
                started.fetch_add(1, AcqRel);
                *o = Some(run(k, p));
                wait_others();
            });
        }
        if let Some((k, (p, o))) = first {
            *o = Some(run(k, p));
            wait_others();
        }
    });
    let wall = t0.elapsed().as_secs_f64();
    let me = rayon::current_thread_index();
    let mut st = STATS.with(|c| c.get());
    st.par_wall_s += wall;
    st.calls += 1;
    let (mut lo, mut hi, mut last_start, mut mine) = (f64::INFINITY, 0.0f64, 0.0f64, 0);
    let mut times = Vec::with_capacity(out.len());
    let res: Vec<R> = out
        .into_iter()
        .flatten()
        .map(|(r, start, dt, th)| {
            times.push(dt);
            st.busy_s += dt;
            lo = lo.min(dt);
            hi = hi.max(dt);
            last_start = last_start.max(start);
            mine += usize::from(th == me);
            r
        })
        .collect();
    st.spread_s += hi - lo;
    st.start_delay_s += last_start;
    st.serialised += u64::from(mine > 1);
    STATS.with(|c| c.set(st));
    (res, times)
}

/// Steps whose measured split targets are pooled before a [`Balance`] moves its boundaries.
const BALANCE_WINDOW: usize = 8;

/// Measured-time balance of one phase's per-thread ranges: the boundaries are kept as
/// fractions of the phase's estimated work (a prefix sum, so they carry over a list
/// rebuild), and every [`BALANCE_WINDOW`] steps they move half-way to the median of the
/// splits that would have equalised the measured part times (the work assumed uniform
/// within each part). A thread slowed for a moment by another process moves the median
/// little. The split never changes a result (see the module notes).
#[derive(Debug, Clone, Default)]
pub(crate) struct Balance {
    /// nt + 1 boundaries as fractions of the estimated work (0 first, 1 last).
    phi: Vec<f64>,
    /// One-shot targets of the last steps (nt + 1 each).
    window: Vec<Vec<f64>>,
}

impl Balance {
    /// The fractions for `nt` threads (reset to equal work when the count changed).
    pub(crate) fn fractions(&mut self, nt: usize) -> &[f64] {
        if self.phi.len() != nt + 1 {
            self.phi = (0..=nt).map(|k| k as f64 / nt as f64).collect();
            self.window.clear();
        }
        &self.phi
    }

    /// Ranges (nt + 1 offsets) over 0..n for the fractions of the work `prefix` (n + 1).
    pub(crate) fn ranges(&mut self, prefix: &[u64], nt: usize) -> Vec<usize> {
        let n = prefix.len().saturating_sub(1);
        let total = prefix.last().copied().unwrap_or(0) as f64;
        let phi = self.fractions(nt.max(1)).to_vec();
        let mut out = Vec::with_capacity(phi.len());
        out.push(0);
        for &f in &phi[1..phi.len() - 1] {
            let lo = out[out.len() - 1];
            let target = (f * total) as u64;
            out.push(lo + prefix[lo..n].partition_point(|&c| c < target));
        }
        out.push(n);
        out
    }

    /// Records the run time of each part of one call (as many as fractions − 1; others
    /// are ignored) and returns whether the boundaries moved.
    pub(crate) fn observe(&mut self, times: &[f64]) -> bool {
        let nt = self.phi.len().saturating_sub(1);
        if nt < 2 || times.len() != nt {
            return false;
        }
        let total: f64 = times.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            return false;
        }
        // cumulative time over the fractions, piecewise linear; invert at k·total/nt
        let mut target = Vec::with_capacity(nt + 1);
        target.push(0.0);
        let mut k = 0;
        let mut acc = 0.0;
        for j in 1..nt {
            let c = total * j as f64 / nt as f64;
            while k < nt - 1 && acc + times[k] < c {
                acc += times[k];
                k += 1;
            }
            let width = self.phi[k + 1] - self.phi[k];
            let f = if times[k] > 0.0 {
                self.phi[k] + width * ((c - acc) / times[k]).clamp(0.0, 1.0)
            } else {
                self.phi[k + 1]
            };
            target.push(f.max(target[j - 1]));
        }
        target.push(1.0);
        self.window.push(target);
        if self.window.len() < BALANCE_WINDOW {
            return false;
        }
        let min_w = 0.05 / nt as f64;
        for j in 1..nt {
            let mut v: Vec<f64> = self.window.iter().map(|t| t[j]).collect();
            v.sort_by(f64::total_cmp);
            let med = v[v.len() / 2];
            let f = self.phi[j] + 0.5 * (med - self.phi[j]);
            // keep every part at least min_w wide
            let lo = self.phi[j - 1] + min_w;
            let hi = 1.0 - min_w * (nt - j) as f64;
            self.phi[j] = f.clamp(lo, hi.max(lo));
        }
        self.window.clear();
        true
    }
}

/// 0..n in one contiguous range of about equal length per thread of the current pool.
pub(crate) fn even_ranges(n: usize) -> Vec<(usize, usize)> {
    let nt = threads();
    (0..nt).map(|t| (n * t / nt, n * (t + 1) / nt)).collect()
}

/// Splits `v` into consecutive mutable slices at the given (ascending) offsets (the first
/// offset is the start of `v`).
pub(crate) fn split_at_offsets<'a, T>(mut v: &'a mut [T], offsets: &[usize]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(offsets.len().saturating_sub(1));
    for w in offsets.windows(2) {
        let (a, b) = v.split_at_mut(w[1] - w[0]);
        out.push(a);
        v = b;
    }
    out
}

/// Ranges for `nt` threads (nt + 1 offsets over 0..n, n = cost.len() − 1) with about equal
/// work, `cost` being the (non-decreasing) prefix sum of the work per particle.
pub(crate) fn balanced_ranges(cost: &[u64], nt: usize) -> Vec<usize> {
    let nt = nt.max(1);
    let n = cost.len().saturating_sub(1);
    let total = cost.last().copied().unwrap_or(0);
    let mut out = Vec::with_capacity(nt + 1);
    out.push(0);
    for t in 1..nt {
        let target = total * t as u64 / nt as u64;
        // first i >= the previous offset with cost[i] >= target
        let lo = out[out.len() - 1];
        out.push(lo + cost[lo..n].partition_point(|&c| c < target));
    }
    out.push(n);
    out
}

/// Stable counting sort of the indices 0..keys.len() by key (< `nk`), in parallel: one
/// contiguous run of elements per thread counts its keys, the per-key offsets follow from
/// the counts in thread order, and each run places its elements. Returns (start: nk + 1
/// offsets, order: the element indices grouped by key, ascending within a key, pos: the
/// position of each element in `order`). The result does not depend on the thread count.
pub(crate) fn counting_sort(keys: &[u32], nk: usize) -> (Vec<u32>, Vec<u32>, Vec<u32>) {
    use std::sync::atomic::{AtomicU32, Ordering::Relaxed};
    let m = keys.len();
    let nt = threads().min(m.div_ceil(4096)).max(1);
    if nt == 1 {
        // serial: count, prefix, place
        let mut start = vec![0u32; nk + 1];
        for &k in keys {
            start[k as usize + 1] += 1;
        }
        for k in 0..nk {
            start[k + 1] += start[k];
        }
        let mut fill = start[..nk].to_vec();
        let mut order = vec![0u32; m];
        let mut pos = vec![0u32; m];
        for (e, &k) in keys.iter().enumerate() {
            let f = fill[k as usize];
            fill[k as usize] = f + 1;
            order[f as usize] = e as u32;
            pos[e] = f;
        }
        return (start, order, pos);
    }
    let runs: Vec<usize> = (0..=nt).map(|t| m * t / nt).collect();
    // 1. each run counts its keys
    let mut counts: Vec<Vec<u32>> = each_part((0..nt).collect(), |_, t: usize| {
        let mut c = vec![0u32; nk];
        for &k in &keys[runs[t]..runs[t + 1]] {
            c[k as usize] += 1;
        }
        c
    });
    // 2. key ranges, one per thread: their totals (in parallel), their bases in order, then
    // (in parallel) start[k] and each run's first slot in key k
    let kr: Vec<usize> = (0..=nt).map(|u| nk * u / nt).collect();
    let sums: Vec<u64> = {
        let cref = &counts;
        each_part((0..nt).collect(), |_, u: usize| {
            cref.iter()
                .map(|c| c[kr[u]..kr[u + 1]].iter().map(|&x| x as u64).sum::<u64>())
                .sum()
        })
    };
    let mut bases = Vec::with_capacity(nt);
    let mut acc = 0u64;
    for s in &sums {
        bases.push(acc as u32);
        acc += s;
    }
    let mut start = vec![0u32; nk + 1];
    start[nk] = acc as u32;
    let mut by_range: Vec<(Vec<&mut [u32]>, &mut [u32])> = Vec::with_capacity(nt);
    {
        let mut per_run: Vec<std::vec::IntoIter<&mut [u32]>> = counts
            .iter_mut()
            .map(|c| split_at_offsets(c, &kr).into_iter())
            .collect();
        for st in split_at_offsets(&mut start[..nk], &kr) {
            let cs: Vec<&mut [u32]> = per_run.iter_mut().filter_map(|it| it.next()).collect();
            by_range.push((cs, st));
        }
    }
    each_part(by_range, |u, (mut cs, st)| {
        let mut acc = bases[u];
        for k in 0..st.len() {
            st[k] = acc;
            for c in cs.iter_mut() {
                let n = c[k];
                c[k] = acc;
                acc += n;
            }
        }
    });
    // 3. each run places its elements (cursors = relative first slot + range base)
    let order: Vec<AtomicU32> = (0..m).map(|_| AtomicU32::new(0)).collect();
    let mut pos = vec![0u32; m];
    let parts: Vec<_> = split_at_offsets(&mut pos, &runs)
        .into_iter()
        .zip(counts)
        .collect();
    each_part(parts, |t, (pc, mut fill)| {
        let e0 = runs[t];
        for (l, &k) in keys[e0..runs[t + 1]].iter().enumerate() {
            let k = k as usize;
            let f = fill[k];
            fill[k] = f + 1;
            pc[l] = f;
            order[f as usize].store((e0 + l) as u32, Relaxed);
        }
    });
    let order = order.into_iter().map(|a| a.into_inner()).collect();
    (start, order, pos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_cover_and_balance() {
        // 10 particles, cost prefix 4 i + 8 min(i, 5): total 80, half 40 first reached at
        // i = 4 (48; i = 3: 36)
        let cost: Vec<u64> = (0..=10u64).map(|i| 4 * i + 8 * i.min(5)).collect();
        let r = balanced_ranges(&cost, 2);
        assert_eq!(r, vec![0, 4, 10]);
        assert_eq!(balanced_ranges(&[0], 2), vec![0, 0, 0]);
        let r3 = balanced_ranges(&cost, 3);
        assert!(r3.windows(2).all(|w| w[0] <= w[1]) && r3[3] == 10);
    }

    #[test]
    fn balance_moves_work_from_the_slow_part() {
        let mut b = Balance::default();
        // 100 particles of equal estimated work
        let prefix: Vec<u64> = (0..=100u64).collect();
        assert_eq!(b.ranges(&prefix, 2), vec![0, 50, 100]);
        // part 0 measured 3x as long as part 1: the equalising split puts the boundary at
        // 2/3 of part 0 (fraction 1/3); after a window the boundary moves half-way there
        for k in 0..BALANCE_WINDOW {
            let moved = b.observe(&[3e-4, 1e-4]);
            assert_eq!(moved, k + 1 == BALANCE_WINDOW);
        }
        let f = b.fractions(2)[1];
        assert!((f - (0.5 + 0.5 * (1.0 / 3.0 - 0.5))).abs() < 1e-12, "{f}");
        assert_eq!(b.ranges(&prefix, 2), vec![0, 41, 100]);
        // one outlier in a window does not move the median
        let mut c = Balance::default();
        c.fractions(2);
        for k in 0..BALANCE_WINDOW {
            c.observe(if k == 3 { &[9e-3, 1e-4] } else { &[1e-4, 1e-4] });
        }
        assert!((c.fractions(2)[1] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn counting_sort_is_stable_and_thread_independent() {
        let keys: Vec<u32> = (0..20_000u32).map(|i| (i * 7919 + i / 3) % 97).collect();
        let serial = counting_sort(&keys, 97);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let par = pool.install(|| counting_sort(&keys, 97));
        assert_eq!(serial, par);
        let (start, order, pos) = serial;
        assert_eq!(start[97] as usize, keys.len());
        for k in 0..97 {
            let run = &order[start[k] as usize..start[k + 1] as usize];
            assert!(run.windows(2).all(|w| w[0] < w[1]), "stable");
            assert!(run.iter().all(|&e| keys[e as usize] == k as u32));
        }
        for (e, &p) in pos.iter().enumerate() {
            assert_eq!(order[p as usize] as usize, e);
        }
    }

    #[test]
    fn team_runs_the_parts_and_ends_on_return_and_on_panic() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let out = pool.install(|| {
            with_team(|| {
                (0..50)
                    .map(|s| each_part(vec![s, s + 1], |k, p: usize| k + p))
                    .collect::<Vec<_>>()
            })
        });
        assert_eq!(out[49], vec![49, 51]);
        // a panic in the run ends the loops and reaches the caller (no hang)
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pool.install(|| with_team(|| panic!("step failed")))
        }));
        assert!(r.is_err());
    }

    #[test]
    fn each_part_runs_every_part_once_in_order() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let out = pool.install(|| each_part((0..5).collect(), |k, p: usize| (k, p * 10)));
        assert_eq!(out, vec![(0, 0), (1, 10), (2, 20), (3, 30), (4, 40)]);
    }
}
