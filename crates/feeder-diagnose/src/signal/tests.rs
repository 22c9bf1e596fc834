use super::*;

/// Deterministic normal noise (Box–Muller on a 64-bit LCG) for tests.
fn noise(n: usize, sigma: f64, seed: u64) -> Vec<f64> {
    let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
    let mut u = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| sigma * (-2.0 * u().ln()).sqrt() * (2.0 * std::f64::consts::PI * u()).cos())
        .collect()
}

#[test]
fn rms_resampling_of_a_sine_like_trace() {
    // trace alternating 3 and 4 each 1 ms: RMS over any even window = √12.5, mean 3.5
    let v: Vec<f64> = (0..10_000)
        .map(|i| if i % 2 == 0 { 3.0 } else { 4.0 })
        .collect();
    let tr = UniformTrace {
        dt_s: 1e-3,
        values: &v,
        before: 0.0,
    };
    let t: Vec<f64> = (1..=9).map(|k| k as f64).collect();
    let r = resample(&tr, &t, 0.0, Some(0.1), Averaging::Rms);
    for x in &r {
        assert!((x - 12.5f64.sqrt()).abs() < 1e-9, "{x}");
    }
    let m = resample(&tr, &t, 0.0, None, Averaging::Mean);
    for x in &m {
        assert!((x - 3.5).abs() < 1e-9, "{x}");
    }
}

#[test]
fn resampling_covers_switch_on_partially() {
    // constant 10 A from switch-on at recording time 2.25 s; 1 Hz mean samples
    let v = vec![10.0; 10_000];
    let tr = UniformTrace {
        dt_s: 1e-3,
        values: &v,
        before: 0.0,
    };
    let t = [1.0, 2.0, 3.0, 4.0];
    let m = resample(&tr, &t, 2.25, None, Averaging::Mean);
    assert!((m[0]).abs() < 1e-12 && m[1].abs() < 1e-12);
    assert!((m[2] - 7.5).abs() < 1e-9, "{}", m[2]);
    assert!((m[3] - 10.0).abs() < 1e-9);
    let r = resample(&tr, &t, 2.25, None, Averaging::Rms);
    assert!((r[2] - (0.75f64 * 100.0).sqrt()).abs() < 1e-9);
    let i = resample(&tr, &t, 2.25, None, Averaging::Instant);
    assert_eq!(i, vec![0.0, 0.0, 10.0, 10.0]);
}

/// Variable-length intervals integrate exactly: 20 A on [0, 0.5), 10 A on [0.5, 3).
#[test]
fn piecewise_resampling_handles_uneven_intervals() {
    let ends = [0.25, 0.5, 1.0, 3.0];
    let values = [20.0, 20.0, 10.0, 10.0];
    let t = [0.5, 1.0, 3.0, 5.0];
    let r = resample_pw(&ends, &values, 0.0, &t, 0.0, Some(1.0), Averaging::Rms);
    assert!((r[0] - 200f64.sqrt()).abs() < 1e-9, "{}", r[0]);
    assert!((r[1] - 250f64.sqrt()).abs() < 1e-9, "{}", r[1]);
    assert!((r[2] - 10.0).abs() < 1e-9 && (r[3] - 10.0).abs() < 1e-9);
    let m = resample_pw(&ends, &values, 0.0, &t, 0.0, Some(1.0), Averaging::Mean);
    assert!((m[1] - 15.0).abs() < 1e-9, "{}", m[1]);
    let i = resample_pw(
        &ends,
        &values,
        7.0,
        &[-1.0, 0.1, 0.7],
        0.0,
        None,
        Averaging::Instant,
    );
    assert_eq!(i, vec![7.0, 20.0, 10.0]);
}

/// A window across the split of a fine and a coarse trace integrates both parts: with
/// a fine 20 A and a coarse 10 A, a 1-s RMS window half over each reads √((400+100)/2).
#[test]
fn split_resampling_integrates_both_parts() {
    let f = vec![20.0; 500];
    let c = vec![10.0; 100];
    let fine = UniformTrace {
        dt_s: 1e-3,
        values: &f,
        before: 0.0,
    };
    let coarse = UniformTrace {
        dt_s: 0.05,
        values: &c,
        before: 0.0,
    };
    let t = [0.5, 1.0, 3.0];
    let r = resample_split(&fine, 0.5, &coarse, &t, 0.0, Some(1.0), Averaging::Rms);
    // first window [−0.5, 0.5]: half before switch-on (0 A), half fine
    assert!((r[0] - (0.5f64 * 400.0).sqrt()).abs() < 1e-9, "{}", r[0]);
    assert!(
        (r[1] - (0.5f64 * 400.0 + 0.5 * 100.0).sqrt()).abs() < 1e-9,
        "{}",
        r[1]
    );
    assert!((r[2] - 10.0).abs() < 1e-9, "{}", r[2]);
    let m = resample_split(&fine, 0.5, &coarse, &t, 0.0, Some(1.0), Averaging::Mean);
    assert!((m[1] - 15.0).abs() < 1e-9, "{}", m[1]);
}

#[test]
fn offset_is_recovered_from_coarse_mean_samples() {
    // model: inrush 800 A for 1 s decaying to 130 A; recording at 1 Hz, switch-on 3.37 s
    let dt = 1e-3;
    let v: Vec<f64> = (0..30_000)
        .map(|i| {
            let t = i as f64 * dt;
            130.0 + 670.0 * (-(t / 1.5).powi(4)).exp()
        })
        .collect();
    let tr = UniformTrace {
        dt_s: dt,
        values: &v,
        before: 0.0,
    };
    let t: Vec<f64> = (0..30).map(|k| k as f64).collect();
    let truth = 3.37;
    let nz = noise(t.len(), 2.0, 7);
    let rec: Vec<f64> = resample(&tr, &t, truth, None, Averaging::Mean)
        .iter()
        .zip(&nz)
        .map(|(a, b)| a + b)
        .collect();
    let coarse = threshold_onset(&t, &rec, 0.5).unwrap();
    let (est, _) = estimate_offset(
        |o| {
            let m = resample(&tr, &t, o, None, Averaging::Mean);
            m.iter().zip(&rec).map(|(a, b)| (a - b).powi(2)).sum()
        },
        coarse - 2.0,
        coarse + 1.0,
        0.05,
    );
    assert!((est - truth).abs() < 0.02, "estimated {est}, true {truth}");
}

#[test]
fn xcorr_finds_shift() {
    let a: Vec<f64> = (0..200).map(|k| ((k as f64) * 0.1).sin()).collect();
    let b: Vec<f64> = (0..200).map(|k| ((k as f64 - 7.0) * 0.1).sin()).collect();
    assert_eq!(xcorr_lag(&a, &b, 20), 7);
}

#[test]
fn noise_sigma_ignores_smooth_content() {
    let n = 2000;
    let nz = noise(n, 1.5, 3);
    let x: Vec<f64> = (0..n)
        .map(|k| {
            let t = k as f64 * 0.02;
            100.0 + 20.0 * (2.0 * std::f64::consts::PI * 0.3 * t).sin() + 2.0 * t + nz[k]
        })
        .collect();
    let s = noise_sigma(&x);
    // the MAD estimate of σ from 2000 samples is within ~5 %
    assert!((s - 1.5).abs() < 0.12, "{s}");
}

#[test]
fn excess_windows_locate_a_bump() {
    let n = 1500;
    let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.02).collect();
    let mut r = noise(n, 1.0, 11);
    for v in r.iter_mut().take(700).skip(500) {
        *v += 6.0;
    }
    let w = excess_windows(&t, &r, 1.0, 0.5, 0.5, 3);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        (w[0].t0_s - 10.0).abs() < 0.5 && (w[0].t1_s - 14.0).abs() < 0.5,
        "{w:?}"
    );
    // pure noise: no window
    let r = noise(n, 1.0, 12);
    assert!(excess_windows(&t, &r, 1.0, 0.5, 0.5, 3).is_empty());
}

#[test]
fn change_points_find_two_steps() {
    let mut x = noise(600, 1.0, 5);
    for v in x.iter_mut().take(400).skip(200) {
        *v += 5.0;
    }
    let cp = change_points(&x, 1.0, 25.0, 5);
    assert_eq!(cp.len(), 2, "{cp:?}");
    assert!((cp[0] as i64 - 200).abs() <= 3 && (cp[1] as i64 - 400).abs() <= 3);
}

#[test]
fn characterise_periodic_step_drift() {
    let n = 1000;
    let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.05).collect();
    let nz = noise(n, 0.5, 9);
    let per: Vec<f64> = t
        .iter()
        .zip(&nz)
        .map(|(t, e)| 4.0 * (2.0 * std::f64::consts::PI * 0.27 * t + 0.4).sin() + e)
        .collect();
    let c = characterise(&t, &per, 0.5);
    assert_eq!(c.kind, "periodic", "{c:?}");
    assert!((c.freq_hz.unwrap() - 0.27).abs() < 0.005, "{c:?}");
    let step: Vec<f64> = t
        .iter()
        .zip(&nz)
        .map(|(t, e)| if *t > 20.0 { 5.0 } else { 0.0 } + e)
        .collect();
    assert_eq!(characterise(&t, &step, 0.5).kind, "step");
    let drift: Vec<f64> = t.iter().zip(&nz).map(|(t, e)| 0.2 * t + e).collect();
    assert_eq!(characterise(&t, &drift, 0.5).kind, "drift");
}
