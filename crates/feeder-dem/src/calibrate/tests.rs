//! Tests of the calibration: file format, pooling, search, response line, writing. One file:
//! the tests share the fixtures at its top (the archived default scenario and its stored runs).

use super::*;

/// tests/fixtures/coarse_layer_default/: the default scenario before the fine-layer default, with
/// its calibration file, the stored single-path runs (fingerprint
/// 29c1f91f004ec26e) that the re-fit and fingerprint-stability tests read.
fn archived_default_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/coarse_layer_default")
}

fn archived_default() -> Scenario {
    Scenario::load(&archived_default_dir().join("cv014.toml")).unwrap()
}

#[test]
fn block_standard_error() {
    // 10 blocks of 5 samples with block means 0, 1, …, 9: mean 4.5, SE = sd(0..9)/√10
    let x: Vec<f64> = (0..50).map(|i| (i / 5) as f64).collect();
    let (m, se) = block_mean_se(&x, 10);
    let sd = ((0..10).map(|k| (k as f64 - 4.5).powi(2)).sum::<f64>() / 9.0).sqrt();
    assert!((m - 4.5).abs() < 1e-12);
    assert!((se - sd / 10f64.sqrt()).abs() < 1e-12);
    // constant signal: no error
    assert_eq!(block_mean_se(&[3.0; 40], 10).1, 0.0);
}

#[test]
fn dates() {
    assert_eq!(date_of_unix(0).unwrap(), "1970-01-01");
    assert_eq!(date_of_unix(951_782_400).unwrap(), "2000-02-29");
    assert_eq!(date_of_unix(1_798_761_599).unwrap(), "2026-12-31");
    assert_eq!(date_of_unix(i64::MAX), None);
    // the clock's forms
    assert_eq!(today().len(), 10);
    assert_eq!(now_utc().len(), 19);
}

#[test]
fn particle_model_text_names_the_layers_and_resupply() {
    // the default before the fine-layer default: fine spheres R 0.05 up to 0.3 m, coarse R 0.08 above,
    // no resupply
    let sc = archived_default();
    let mut st = DemSettings::from_scenario(&sc).unwrap();
    let t = particle_model_text(&st);
    assert!(t.contains("fine spheres R 0.05 m up to 0.3 m"), "{t}");
    assert!(
        t.contains("R 0.08 m above") && !t.contains("resupplied"),
        "{t}"
    );
    // fine through the slice, resupplied (lab/experiments/cv014_fine_resupply_stream_cal.toml)
    st.fine_layer_m = 3.0;
    st.resupply = true;
    let t = particle_model_text(&st);
    assert!(t.contains("through the 1.3 m slice"), "{t}");
    assert!(
        t.ends_with("resupplied from above") && !t.contains("0.08"),
        "{t}"
    );
    assert!(t.contains("fine radii 0.045–0.050 m"), "{t}");
    // a broad grading and cohesion are named
    st.radius_spread = 0.4;
    st.cohesion_energy_density_j_m3 = 5e6;
    let t = particle_model_text(&st);
    assert!(t.contains("fine radii 0.030–0.050 m"), "{t}");
    assert!(t.ends_with("coal–coal cohesion k 5.000e6 J/m³"), "{t}");
    st.fill_top_up = true;
    let t = particle_model_text(&st);
    assert!(t.contains("topped up in the fill, resupplied"), "{t}");
}

#[test]
fn stream_match_text_of_one_run() {
    // the R 0.04 run of lab/experiments/fine_r040: 873 kg/m³ at ρp 1692.9
    let m = StreamMatch {
        target_kg_m3: 860.0,
        packing_fraction: 873.0 / 1692.9,
        runs: 1,
        nearest_run: Some((1.829, 873.0)),
        within_tolerance: true,
    };
    let t = stream_match_text(860.0 / m.packing_fraction, &m);
    assert!(
        t.contains("ρp = 1667.7") && t.contains("of the one run"),
        "{t}"
    );
    assert!(!t.contains("1 runs") && t.contains("+1.5 %"), "{t}");
}

#[test]
fn response_text_of_two_runs_has_no_nan() {
    let pts = [(1.8, 88.69, 2.98), (1.8446, 92.07, 3.03)];
    let r = response_line(&pts, TARGET_SHEAR_KN).unwrap();
    let t = response_text(Some(&r));
    assert!(!t.contains("NaN") && t.contains("no χ²"), "{t}");
}

#[test]
fn response_line_recovers_a_known_line() {
    // F = 40·s − 10 exactly, equal SE: the line crosses 90.89 at s = 100.89/40
    let pts: Vec<(f64, f64, f64)> = [2.3, 2.5, 2.7]
        .iter()
        .map(|&s| (s, 40.0 * s - 10.0, 1.0))
        .collect();
    let r = response_line(&pts, TARGET_SHEAR_KN).unwrap();
    assert!((r.slope_kn - 40.0).abs() < 1e-9);
    assert!((r.s_star - 100.89 / 40.0).abs() < 1e-9);
    // SE of s* = sqrt(var_F̄ + d²·var_b)/b with var_F̄ = 1/3, var_b = 1/Sxx = 1/0.08
    let d = 100.89 / 40.0 - 2.5;
    let want = (1.0 / 3.0 + d * d / 0.08_f64).sqrt() / 40.0;
    assert!(
        (r.s_star_se - want).abs() < 1e-9,
        "{} vs {want}",
        r.s_star_se
    );
    // a far-off run (s = 1, 36 kN) is left out when two runs lie within ± 30 %
    let mut p2 = pts.clone();
    p2.push((1.0, 36.0, 1.0));
    assert_eq!(response_line(&p2, TARGET_SHEAR_KN).unwrap().n, 3);
    // one run: no line
    assert!(response_line(&pts[..1], TARGET_SHEAR_KN).is_none());
}

/// A run record of the current set-up at scale s with shear F ± se (friction on the path).
fn rec(base: &Friction, fp: &Fingerprint, s: f64, f: f64, se: f64) -> RunRecord {
    let fr = scaled(base, s);
    RunRecord {
        scale: s,
        mu_s_coal_coal: round4(fr.mu_s_coal_coal),
        mu_s_coal_steel: round4(fr.mu_s_coal_steel),
        mu_s_coal_rubber: round4(fr.mu_s_coal_rubber),
        mu_r: round4(fr.mu_r),
        shear_kn: f,
        shear_se_kn: se,
        peak_kn: Some(f + 5.0),
        particle_density_kg_m3: None,
        stream_density_kg_m3: None,
        outlet_load_kn: None,
        outlet_target_kn: None,
        wall_s: 600.0,
        fill_seed: fill_seed(&fr),
        generator_seed: None,
        fingerprint: Some(fp.hash.clone()),
        made_by: "test".into(),
        pooled: false,
        skipped_because: String::new(),
        fingerprint_vouched_by: String::new(),
    }
}

fn source(label: &str, records: Vec<RunRecord>, is_target: bool) -> RunSource {
    RunSource {
        label: label.into(),
        records,
        fingerprints: BTreeMap::new(),
        is_target,
    }
}

fn test_fingerprint(g: f64) -> Fingerprint {
    let mut f = BTreeMap::new();
    f.insert("coal_shear_modulus_pa".to_string(), g.to_string());
    f.insert("fill_revision".to_string(), "2".to_string());
    Fingerprint {
        hash: hash_fields(&f),
        fields: f,
    }
}

/// The first rows of models/dem_calibration.toml (before per-run records).
fn legacy_rows() -> Vec<Vec<f64>> {
    vec![
        vec![1.43, 1.17, 1.56, 0.39, 97.22, 5.22, 315.0],
        vec![1.3369, 1.0939, 1.4585, 0.3646, 83.85, 2.09, 538.0],
        vec![1.386, 1.134, 1.5119, 0.378, 88.09, 1.76, 373.0],
        vec![1.4053, 1.1498, 1.533, 0.3833, 85.59, 2.38, 759.0],
        vec![1.4923, 1.221, 1.628, 0.407, 93.48, 4.51, 589.0],
    ]
}

/// Weighted line through (s, F, SE) from the 2 × 2 normal equations in raw sums (not
/// the centred form of `response_line`): F = a + b s, w = 1/max(SE, 0.5)²; s* = (T − a)/b.
fn normal_equations_s_star(pts: &[(f64, f64, f64)], target: f64) -> f64 {
    let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &(x, y, e) in pts {
        let w = 1.0 / e.max(MIN_SE_KN).powi(2);
        sw += w;
        sx += w * x;
        sy += w * y;
        sxx += w * x * x;
        sxy += w * x * y;
    }
    let det = sw * sxx - sx * sx;
    let b = (sw * sxy - sx * sy) / det;
    let a = (sxx * sy - sx * sxy) / det;
    (target - a) / b
}

#[test]
fn merged_and_new_runs_pool_like_one_fit_of_all() {
    let base = Friction::default();
    let fp = test_fingerprint(1e8);
    // F = 90.89 + 36 (s − 2.6) ± scatter, SEs 1.5–4.5 kN
    let all: Vec<(f64, f64, f64)> = [
        (2.40, -3.1, 2.0),
        (2.50, 2.4, 1.5),
        (2.60, 4.0, 4.5),
        (2.65, -2.2, 2.5),
        (2.70, 1.1, 3.0),
        (2.55, -0.7, 2.0),
    ]
    .iter()
    .map(|&(s, e, se)| (s, TARGET_SHEAR_KN + 36.0 * (s - 2.6) + e, se))
    .collect();
    let earlier: Vec<RunRecord> = all[..4]
        .iter()
        .map(|p| rec(&base, &fp, p.0, p.1, p.2))
        .collect();
    let m = merge_runs(
        &[source("file", earlier, true)],
        &fp,
        &base.into(),
        None,
        Matched::Plateau,
    );
    assert_eq!((m.pooled.len(), m.skipped.len()), (4, 0), "{:?}", m.skipped);
    let mut pts: Vec<_> = m
        .pooled
        .iter()
        .filter_map(|r| r.point(Matched::Plateau))
        .collect();
    pts.extend_from_slice(&all[4..]);
    let pooled = response_line(&pts, TARGET_SHEAR_KN).unwrap();
    let once = response_line(&all, TARGET_SHEAR_KN).unwrap();
    assert_eq!(pooled.n, 6);
    assert!((pooled.s_star - once.s_star).abs() < 1e-12);
    assert!((pooled.s_star_se - once.s_star_se).abs() < 1e-12);
    // and both are the normal-equation solution
    let want = normal_equations_s_star(&all, TARGET_SHEAR_KN);
    assert!(
        (once.s_star - want).abs() < 1e-9,
        "{} vs {want}",
        once.s_star
    );
    // the new runs alone give another crossing: the merge did change the fit
    let alone = response_line(&all[4..], TARGET_SHEAR_KN).unwrap();
    assert!((alone.s_star - once.s_star).abs() > 1e-3);
}

#[test]
fn mismatched_fingerprints_are_skipped_and_named() {
    let base = Friction::default();
    let now = test_fingerprint(1e8);
    let old = test_fingerprint(1e6);
    let mut target = source(
        "models/dem_calibration.toml",
        vec![
            rec(&base, &old, 2.5, 88.0, 2.0),
            rec(&base, &now, 2.6, 91.0, 2.0),
        ],
        true,
    );
    target
        .fingerprints
        .insert(old.hash.clone(), old.fields.clone());
    let other = source("other.toml", vec![rec(&base, &old, 2.7, 94.0, 2.0)], false);
    let m = merge_runs(&[target, other], &now, &base.into(), None, Matched::Plateau);
    assert_eq!(m.pooled.len(), 1);
    assert_eq!(m.pooled[0].scale, 2.6);
    assert_eq!(m.skipped.len(), 2);
    let why = &m.skipped[0].1.skipped_because;
    assert!(
        why.contains("other model settings")
            && why.contains("coal_shear_modulus_pa 1000000 → 100000000"),
        "{why}"
    );
    // the calibration file's skipped run is written back, the other file's is not
    assert_eq!(m.keep.len(), 2);
    assert!(!m.keep[0].pooled && m.keep[1].pooled);
    // an unknown fingerprint is skipped too
    let m = merge_runs(
        &[source("f", vec![rec(&base, &old, 2.5, 88.0, 2.0)], true)],
        &now,
        &base.into(),
        None,
        Matched::Plateau,
    );
    assert!(m.skipped[0].1.skipped_because.contains("not listed"));
}

#[test]
fn unfingerprinted_runs_need_the_flag_and_the_path() {
    let base = Friction::default();
    let fp = test_fingerprint(1e8);
    let legacy = legacy_records(&legacy_rows(), &base).unwrap();
    let src = || source("f", legacy.clone(), true);
    let m = merge_runs(&[src()], &fp, &base.into(), None, Matched::Plateau);
    assert_eq!((m.pooled.len(), m.skipped.len()), (0, 5));
    assert!(
        m.skipped[0]
            .1
            .skipped_because
            .contains("--merge-unfingerprinted")
    );
    assert_eq!(
        m.keep.len(),
        5,
        "skipped runs of the calibration file are kept"
    );
    let m = merge_runs(&[src()], &fp, &base.into(), Some("inv"), Matched::Plateau);
    assert_eq!(m.pooled.len(), 5);
    for r in &m.pooled {
        assert_eq!(r.fingerprint.as_deref(), Some(fp.hash.as_str()));
        assert_eq!(r.fingerprint_vouched_by, "inv");
    }
    // legacy runs record no peak: --peak cannot pool them
    let m = merge_runs(&[src()], &fp, &base.into(), Some("inv"), Matched::Peak);
    assert_eq!(m.pooled.len(), 0);
    // off the path (coal-steel μ of another base): skipped even when vouched for
    let mut rows = legacy_rows();
    rows[0][1] = 1.30;
    let off = legacy_records(&rows, &base).unwrap();
    let m = merge_runs(
        &[source("f", off, true)],
        &fp,
        &base.into(),
        Some("inv"),
        Matched::Plateau,
    );
    assert_eq!(m.pooled.len(), 4);
    assert!(
        m.skipped[0]
            .1
            .skipped_because
            .contains("not on the friction path")
    );
    // a row without its standard error cannot be weighted
    let e = legacy_records(&[vec![1.43, 1.17, 1.56, 0.39, 97.22]], &base).unwrap_err();
    assert!(e.contains("runs[0]"), "{e}");
}

#[test]
fn legacy_scale_is_the_projection_on_the_path() {
    // each row's four μ are s × (0.55, 0.45, 0.60, 0.15) rounded to 4 decimals: every
    // ratio μ/base agrees with the projected s within 0.5e-4/0.15 + 0.5e-4 (s rounding)
    let base = Friction::default();
    let b = [0.55, 0.45, 0.60, 0.15];
    for (r, row) in legacy_records(&legacy_rows(), &base)
        .unwrap()
        .iter()
        .zip(legacy_rows())
    {
        for k in 0..4 {
            assert!((row[k] / b[k] - r.scale).abs() < 0.5e-4 / 0.15 + 0.5e-4);
        }
    }
}

#[test]
fn a_fill_is_pooled_once_and_never_run_again() {
    let base = Friction::default();
    let fp = test_fingerprint(1e8);
    let a = rec(&base, &fp, 2.6, 91.0, 2.0);
    // the same run in two files: pooled once
    let m = merge_runs(
        &[
            source("a", vec![a.clone()], true),
            source("b", vec![a.clone()], false),
        ],
        &fp,
        &base.into(),
        None,
        Matched::Plateau,
    );
    assert_eq!(m.pooled.len(), 1);
    assert!(m.skipped[0].1.skipped_because.contains("the same run"));
    // another result for the same fill: refused
    let mut b = a.clone();
    b.shear_kn = 85.0;
    let m = merge_runs(
        &[source("a", vec![a.clone(), b], true)],
        &fp,
        &base.into(),
        None,
        Matched::Plateau,
    );
    assert_eq!(m.pooled.len(), 1);
    assert!(m.skipped[0].1.skipped_because.contains("already used"));
    // a seed that is not the fill of its friction: refused
    let mut c = rec(&base, &fp, 2.7, 93.0, 2.0);
    c.fill_seed = a.fill_seed.clone();
    let m = merge_runs(
        &[source("a", vec![c], true)],
        &fp,
        &base.into(),
        None,
        Matched::Plateau,
    );
    assert!(m.skipped[0].1.skipped_because.contains("does not belong"));
    // a new run must not repeat a fill in the file
    let used: BTreeSet<String> = [a.fill_seed.clone()].into();
    let err = check_new_seed(&scaled(&base, 2.6), &used, DEFAULT_FILL_SEED, None).unwrap_err();
    assert!(err.to_string().contains("fill seed"), "{err}");
    assert!(check_new_seed(&scaled(&base, 2.61), &used, DEFAULT_FILL_SEED, None).is_ok());
    // the search steps aside by SEED_NUDGE: s + δ, then s − δ
    assert_eq!(
        unused_scale(2.6, &base.into(), &used, DEFAULT_FILL_SEED, &|_| None),
        Some(2.6 + SEED_NUDGE)
    );
    let used2: BTreeSet<String> = [
        a.fill_seed.clone(),
        fill_seed(&scaled(&base, 2.6 + SEED_NUDGE)),
    ]
    .into();
    assert_eq!(
        unused_scale(2.6, &base.into(), &used2, DEFAULT_FILL_SEED, &|_| None),
        Some(2.6 - SEED_NUDGE)
    );
    assert_eq!(
        unused_scale(2.61, &base.into(), &used2, DEFAULT_FILL_SEED, &|_| None),
        Some(2.61)
    );
    // fills 1e-4 apart in s differ in μ at the 4th decimal: different seeds
    assert_ne!(
        fill_seed(&scaled(&base, 2.6)),
        fill_seed(&scaled(&base, 2.6002))
    );
}

#[test]
fn fingerprint_follows_the_model_settings_only() {
    // the scenario of the stored runs: the options added since leave its fingerprint
    let sc = archived_default();
    let setup = CalSetup::new(&sc).unwrap();
    let t = &setup.times;
    let fp = |st: &DemSettings| fingerprint(st, setup.law.as_ref(), t, &setup.path);
    let st = run_settings(&setup.settings, &Friction::default(), t);
    let f0 = fp(&st);
    assert_eq!(f0, setup.fingerprint);
    assert_eq!(f0.fields["fill_revision"], FILL_REVISION.to_string());
    // friction (the scale), threads and VTK output do not change it
    let mut a = run_settings(&setup.settings, &setup.path.at(2.6), t);
    a.threads = 7;
    a.vtk_interval_s = 0.1;
    assert_eq!(fp(&a).hash, f0.hash);
    // the coal stiffness and the fill time do, and the diff names them
    let mut g = st.clone();
    g.coal_shear_modulus_pa *= 10.0;
    g.fill_time_s += 1.0;
    let f1 = fp(&g);
    assert_ne!(f1.hash, f0.hash);
    let d = settings_diff(&f0.fields, &f1.fields);
    assert!(
        d.contains("coal_shear_modulus_pa") && d.contains("fill_time_s"),
        "{d}"
    );
    assert!(!d.contains("hopper_length_m"), "{d}");
    // the fine shape: spheres keep the field the recorded runs carry; another shape
    // changes the hash and the diff names it
    assert_eq!(f0.fields["fine_clumps"], "false");
    assert!(!f0.fields.contains_key("fine_shape"));
    let mut c = st.clone();
    c.fine_shape = crate::FineShape::TetraClumps;
    let fc = fp(&c);
    assert_ne!(fc.hash, f0.hash);
    assert!(settings_diff(&f0.fields, &fc.fields).contains("fine_shape"));
    // the fill key likewise: 3-sphere clumps and tetrahedra fill differently from spheres
    let key = |st: &DemSettings| super::super::run::fill_key(st, setup.law.as_ref());
    let mut c3 = st.clone();
    c3.fine_shape = crate::FineShape::Clumps;
    assert_ne!(key(&c), key(&st));
    assert_ne!(key(&c3), key(&st));
    assert_ne!(key(&c3), key(&c));
    // an option added after the fills were first cached: at its default (off) no field
    // (no key containing `absent`), so the fingerprint and the fill key of the runs made
    // before it stay; stated, both change and the diff names `field`
    let law = setup.law.as_ref();
    let both_change = |c: &DemSettings, absent: &str, field: &str| {
        assert!(!f0.fields.keys().any(|k| k.contains(absent)), "{absent}");
        let f = fp(c);
        assert_ne!(f.hash, f0.hash, "{field}");
        let d = settings_diff(&f0.fields, &f.fields);
        assert!(d.contains(field), "{field}: {d}");
        assert_ne!(
            super::super::run::fill_key(c, law),
            super::super::run::fill_key(&st, law),
            "{field}"
        );
    };
    // `[dem] particle_density_kg_m3`
    assert!(st.particle_density_kg_m3.is_none());
    let mut r = st.clone();
    r.particle_density_kg_m3 = Some(1879.0);
    both_change(&r, "particle_density", "particle_density_kg_m3");
    // the coal–coal cohesion: 0 (cohesionless) is the default
    let mut c = st.clone();
    c.cohesion_energy_density_j_m3 = 1e6;
    both_change(&c, "cohesion", "cohesion_energy_density_j_m3");
    // the fill's top-up
    let mut u = st.clone();
    u.fill_top_up = true;
    both_change(&u, "top_up", "fill_top_up");
    // the servo's load width (absent: the outlet width)
    let mut w = st.clone();
    w.overburden_width_m = Some(0.95);
    both_change(&w, "overburden_width", "overburden_width_m");
}

#[test]
fn refit_of_the_legacy_runs_without_running() {
    // --max-runs 0 with the five legacy runs pooled: s* from the normal equations
    // (independent of response_line's centred form); the hand pool used s rounded to
    // 3 decimals (±5e-4 each), so it agrees within 1e-3
    let sc = archived_default();
    let setup = CalSetup::new(&sc).unwrap();
    let legacy = legacy_records(&legacy_rows(), &setup.path.base).unwrap();
    let m = merge_runs(
        &[source("f", legacy, true)],
        &setup.fingerprint,
        &setup.path,
        Some("test"),
        Matched::Plateau,
    );
    assert_eq!(m.pooled.len(), 5);
    let opts = SearchOptions {
        max_runs: 0,
        ..Default::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let mut log = vec![];
    let c = calibrate(
        &setup,
        dir.path(),
        &opts,
        &m.pooled,
        &BTreeSet::new(),
        &mut |_| {},
        &mut log,
    )
    .unwrap();
    assert!(c.runs.is_empty());
    let pts: Vec<_> = m
        .pooled
        .iter()
        .filter_map(|r| r.point(Matched::Plateau))
        .collect();
    let want = normal_equations_s_star(&pts, TARGET_SHEAR_KN);
    assert!((c.scale - want).abs() < 1e-9, "{} vs {want}", c.scale);
    assert!((c.scale - 2.6234).abs() < 1e-3, "{}", c.scale);
    assert_eq!(c.friction, setup.path.at(c.scale));
    // F(s*) SE = |b|·SE(s*)
    let l = c.response.unwrap();
    assert!((l.shear_se_kn - l.slope_kn * l.s_star_se).abs() < 1e-9);
    assert_eq!(c.within_tolerance, l.shear_se_kn <= 0.02 * TARGET_SHEAR_KN);
    // written and read back: every run, the fingerprint's settings, the friction
    let path = dir.path().join("dem_calibration.toml");
    let mut fps = BTreeMap::new();
    fps.insert(
        setup.fingerprint.hash.clone(),
        setup.fingerprint.fields.clone(),
    );
    write_calibration(&path, &c, "test", &m.keep, &fps).unwrap();
    let back = read_runs(&path, &setup.path.base, true).unwrap();
    assert_eq!(back.records, m.keep);
    assert_eq!(back.fingerprints, fps);
    let f = read_calibration(&path).unwrap();
    assert!((f.mu_s_coal_coal - setup.path.base.mu_s_coal_coal * c.scale).abs() <= 0.5e-4);
    // a second re-fit of the written file pools the same five runs without the flag
    let m2 = merge_runs(
        &[back],
        &setup.fingerprint,
        &setup.path,
        None,
        Matched::Plateau,
    );
    assert_eq!(m2.pooled.len(), 5);
}

#[test]
fn first_new_run_starts_from_the_earlier_runs() {
    assert_eq!(first_scale(None, &[]), 1.0);
    assert_eq!(first_scale(Some(2.5), &[(2.6, 97.22, 5.22)]), 2.5);
    // one earlier run: the ratio step s·T/F
    let one = first_scale(None, &[(2.6, 97.22, 5.22)]);
    assert!((one - 2.6 * TARGET_SHEAR_KN / 97.22).abs() < 1e-12);
    // a line through them: its crossing (F = 40 s − 10 → s* = 100.89/40)
    let pts: Vec<_> = [2.4, 2.8]
        .iter()
        .map(|&s| (s, 40.0 * s - 10.0, 1.0))
        .collect();
    assert!((first_scale(None, &pts) - 100.89 / 40.0).abs() < 1e-9);
}

#[test]
fn flag_errors_name_the_flag() {
    crate::test_support::workspace_cwd();
    let sc = Scenario::default_builtin().unwrap();
    let setup = CalSetup::new(&sc).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for bad in [5.0, 0.1, f64::NAN] {
        let opts = SearchOptions {
            max_runs: 1,
            start_scale: Some(bad),
            ..Default::default()
        };
        let e = calibrate(
            &setup,
            dir.path(),
            &opts,
            &[],
            &BTreeSet::new(),
            &mut |_| {},
            &mut vec![],
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("--start-scale"), "{e}");
    }
    let a = CalibrateArgs {
        no_merge: true,
        merge: vec![dir.path().join("x.toml")],
        ..Default::default()
    };
    let e = earlier_runs(&a, Matched::Plateau, &setup, "t")
        .unwrap_err()
        .to_string();
    assert!(e.contains("--no-merge") && e.contains("--merge"), "{e}");
    let a = CalibrateArgs {
        merge: vec![dir.path().join("missing.toml")],
        ..Default::default()
    };
    let e = earlier_runs(&a, Matched::Plateau, &setup, "t")
        .unwrap_err()
        .to_string();
    assert!(e.contains("--merge") && e.contains("missing.toml"), "{e}");
    // a bad prediction steady time is refused before any run or file is made
    for bad in [0.0, -1.0, f64::NAN] {
        let out = dir.path().join("never");
        let a = CalibrateArgs {
            out_dir: Some(out.clone()),
            prediction_steady_s: Some(bad),
            ..Default::default()
        };
        let e = cli(&a, &mut vec![]).unwrap_err().to_string();
        assert!(e.contains("--prediction-steady"), "{e}");
        assert!(!out.exists());
    }
}

#[test]
fn replicates_are_new_fills_of_the_same_friction() {
    let base = Friction::default();
    let fp = test_fingerprint(1e8);
    let fr = scaled(&base, 2.6);
    // the default generator keeps the identity every stored run has
    assert_eq!(fill_identity(&fr, DEFAULT_FILL_SEED, None), fill_seed(&fr));
    // replicate seeds: distinct, none the default, each a distinct fill identity
    let ids: BTreeSet<String> = (1..=20)
        .map(|k| {
            assert_ne!(replicate_seed(k), DEFAULT_FILL_SEED);
            fill_identity(&fr, replicate_seed(k), None)
        })
        .chain([fill_seed(&fr)])
        .collect();
    assert_eq!(ids.len(), 21);
    // two replicates at the same friction pool beside the default-seed run ...
    let a = rec(&base, &fp, 2.6, 91.0, 2.0);
    let mut b = rec(&base, &fp, 2.6, 89.0, 2.0);
    b.generator_seed = Some(replicate_seed(1));
    b.fill_seed = fill_identity(&fr, replicate_seed(1), None);
    let mut c = b.clone();
    c.generator_seed = Some(replicate_seed(2));
    c.fill_seed = fill_identity(&fr, replicate_seed(2), None);
    c.shear_kn = 93.0;
    let m = merge_runs(
        &[source("a", vec![a.clone(), b.clone(), c], true)],
        &fp,
        &base.into(),
        None,
        Matched::Plateau,
    );
    assert_eq!(m.pooled.len(), 3, "{:?}", m.skipped);
    // ... but a record whose identity is not that of its generator seed is refused
    let mut d = b.clone();
    d.generator_seed = Some(replicate_seed(3));
    let m = merge_runs(
        &[source("a", vec![a, d], true)],
        &fp,
        &base.into(),
        None,
        Matched::Plateau,
    );
    assert_eq!(m.pooled.len(), 1);
    assert!(m.skipped[0].1.skipped_because.contains("generator seed"));
    // the seed is stored as hex text (above 2⁶³: no TOML integer) and reads back
    #[derive(Serialize, Deserialize)]
    struct One {
        run: Vec<RunRecord>,
    }
    let text = toml::to_string(&One {
        run: vec![b.clone()],
    })
    .unwrap();
    assert!(
        text.contains(&format!("generator_seed = \"{:016x}\"", replicate_seed(1))),
        "{text}"
    );
    assert_eq!(toml::from_str::<One>(&text).unwrap().run[0], b);
    let bad = text.replace(&format!("{:016x}", replicate_seed(1)), "xyz");
    let e = toml::from_str::<One>(&bad).err().unwrap().to_string();
    assert!(e.contains("generator_seed"), "{e}");
    // a new run refuses a used identity of its own generator only
    let used: BTreeSet<String> = [fill_identity(&fr, replicate_seed(1), None)].into();
    assert!(check_new_seed(&fr, &used, replicate_seed(1), None).is_err());
    assert!(check_new_seed(&fr, &used, DEFAULT_FILL_SEED, None).is_ok());
}

#[test]
fn fill_scatter_is_the_sample_sd_of_the_replicates() {
    let run = |f: f64, se: f64| CalRun {
        purpose: "replicate",
        scale: 2.6,
        friction: Friction::default(),
        shear_kn: f,
        shear_se_kn: se,
        peak_kn: f + 40.0,
        belt_load_kn: 0.0,
        outlet_load_kn: 0.0,
        outlet_target_kn: f64::NAN,
        fx_walls_kn: [0.0; 3],
        gate_flow_tph: 0.0,
        particle_density_kg_m3: 1357.0,
        stream_density_kg_m3: 727.0,
        settle: Settle::default(),
        fill_cached: false,
        wall_s: 0.0,
        generator_seed: DEFAULT_FILL_SEED,
        stream_matched: false,
    };
    assert!(fill_scatter(&[run(90.0, 2.0)], Matched::Plateau).is_none());
    // 88, 90, 95: mean 91, deviations −3, −1, 4 → s² = 26/2 = 13
    let reps = [run(88.0, 1.0), run(90.0, 2.0), run(95.0, 3.0)];
    let sc = fill_scatter(&reps, Matched::Plateau).unwrap();
    assert!((sc.mean_kn - 91.0).abs() < 1e-12);
    assert!((sc.sd_kn - 13f64.sqrt()).abs() < 1e-12);
    assert!((sc.block_se_kn - 2.0).abs() < 1e-12);
    // the peak is matched with --peak
    assert!((fill_scatter(&reps, Matched::Peak).unwrap().mean_kn - 131.0).abs() < 1e-12);
}

#[test]
fn run_records_round_trip_with_and_without_the_densities() {
    #[derive(Serialize, Deserialize)]
    struct One {
        run: Vec<RunRecord>,
    }
    let base = Friction::default();
    let fp = test_fingerprint(1e8);
    // without: neither key is written, and the record reads back as it was
    let a = rec(&base, &fp, 2.6, 91.0, 2.0);
    let text = toml::to_string(&One {
        run: vec![a.clone()],
    })
    .unwrap();
    assert!(!text.contains("density"), "{text}");
    assert_eq!(toml::from_str::<One>(&text).unwrap().run[0], a);
    // with: both written and read back
    let mut b = a.clone();
    b.particle_density_kg_m3 = Some(1684.0);
    b.stream_density_kg_m3 = Some(866.3);
    let text = toml::to_string(&One {
        run: vec![b.clone()],
    })
    .unwrap();
    assert!(
        text.contains("particle_density_kg_m3 = 1684.0")
            && text.contains("stream_density_kg_m3 = 866.3"),
        "{text}"
    );
    assert_eq!(toml::from_str::<One>(&text).unwrap().run[0], b);
    // a new run's record: ρp and the window mean of the stream density, 0.1 kg/m³
    let mut r = CalRun {
        purpose: "search",
        scale: 1.8,
        friction: scaled(&base, 1.8),
        shear_kn: 105.9,
        shear_se_kn: 1.2,
        peak_kn: 140.0,
        belt_load_kn: 0.0,
        outlet_load_kn: 0.0,
        outlet_target_kn: f64::NAN,
        fx_walls_kn: [0.0; 3],
        gate_flow_tph: 2700.0,
        particle_density_kg_m3: 1684.04,
        stream_density_kg_m3: 865.96,
        settle: Settle::default(),
        fill_cached: false,
        wall_s: 792.0,
        generator_seed: DEFAULT_FILL_SEED,
        stream_matched: false,
    };
    let w = record_of(&r, &fp.hash, "test");
    assert_eq!(w.particle_density_kg_m3, Some(1684.0));
    assert_eq!(w.stream_density_kg_m3, Some(866.0));
    // a run whose stream never formed (NaN) records no stream density
    r.stream_density_kg_m3 = f64::NAN;
    assert_eq!(record_of(&r, &fp.hash, "test").stream_density_kg_m3, None);
    // without the outlet servo no target is recorded; with it, the window's load and the
    // target (0.01 kN) are written and read back
    assert_eq!(w.outlet_target_kn, None);
    r.outlet_load_kn = 119.374;
    r.outlet_target_kn = 123.3817;
    let w = record_of(&r, &fp.hash, "test");
    assert_eq!(
        (w.outlet_load_kn, w.outlet_target_kn),
        (Some(119.37), Some(123.38))
    );
    let text = toml::to_string(&One {
        run: vec![w.clone()],
    })
    .unwrap();
    assert!(
        text.contains("outlet_load_kn = 119.37") && text.contains("outlet_target_kn = 123.38"),
        "{text}"
    );
    assert_eq!(toml::from_str::<One>(&text).unwrap().run[0], w);
}

#[test]
fn a_saturated_outlet_servo_is_flagged() {
    // lab/experiments/spread: gain at the bound 40, 31 % of Vf through the outlet
    let bad = Settle {
        lid_gain: 40.0,
        outlet_ratio: 0.31,
        ..Settle::default()
    };
    let w = bad.overburden_warning().unwrap();
    assert!(
        w.contains("gain bound 40") && w.contains("31 % of Vf"),
        "{w}"
    );
    // converged outlet servo, and the lid mode (gain 1, outlet share below Vf): no warning
    for ok in [(2.5, 0.99), (40.0, 0.97), (1.0, 0.45)] {
        let s = Settle {
            lid_gain: ok.0,
            outlet_ratio: ok.1,
            ..Settle::default()
        };
        assert!(s.overburden_warning().is_none(), "{ok:?}");
    }
}

#[test]
fn the_stored_friction_is_what_the_file_holds() {
    let fr = Friction {
        mu_s_coal_coal: 1.155,
        mu_s_coal_steel: 0.35 * 1.404_362_9,
        mu_s_coal_rubber: 1.26,
        mu_r: 0.315,
    };
    let s = as_stored(&fr);
    assert_eq!(s.mu_s_coal_steel, 0.4915);
    assert_eq!((s.mu_s_coal_coal, s.mu_r), (1.155, 0.315));
    // the file written from it reads back the same friction
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cal.toml");
    let f = CalibrationFile {
        mu_s_coal_coal: s.mu_s_coal_coal,
        mu_s_coal_steel: s.mu_s_coal_steel,
        mu_s_coal_rubber: s.mu_s_coal_rubber,
        mu_r: s.mu_r,
        ..Default::default()
    };
    std::fs::write(&p, toml::to_string(&f).unwrap()).unwrap();
    assert_eq!(read_calibration(&p).unwrap(), s);
}

#[test]
fn skipped_runs_of_one_file_and_reason_share_a_line() {
    let fp = test_fingerprint(1e8);
    let base = Friction::default();
    let r = |s: f64, why: &str| {
        let mut r = rec(&base, &fp, s, 90.0, 2.0);
        r.skipped_because = why.into();
        r
    };
    let skipped = vec![
        ("a.toml".to_string(), r(2.6, "other settings")),
        ("a.toml".to_string(), r(2.4308, "other settings")),
        ("a.toml".to_string(), r(1.0, "no load recorded")),
        ("b.toml".to_string(), r(2.6, "other settings")),
    ];
    let l = skipped_lines(&skipped);
    assert_eq!(
        l,
        [
            "skipped 2 runs, s 2.6000, 2.4308 (a.toml): other settings",
            "skipped s 1.0000 (a.toml): no load recorded",
            "skipped s 2.6000 (b.toml): other settings",
        ]
    );
}

#[test]
fn the_matched_quantity_is_the_flag_else_the_scenario_else_the_plateau() {
    crate::test_support::workspace_cwd();
    let sc = Scenario::default_builtin().unwrap();
    // the shipped CV014 states target-load
    assert_eq!(matched_quantity(None, &sc).unwrap().0, Matched::TargetLoad);
    assert!(
        matched_quantity(None, &sc)
            .unwrap()
            .1
            .contains("calibration_match")
    );
    assert_eq!(
        matched_quantity(Some(Matched::Peak), &sc).unwrap(),
        (Matched::Peak, "")
    );
    // without the key: the plateau
    let old = archived_default();
    assert_eq!(
        matched_quantity(None, &old).unwrap(),
        (Matched::Plateau, "")
    );
    // not a run setting: the fingerprint is the same with any
    let mut other = sc.clone();
    other.dem.as_mut().unwrap().calibration_match = Some("plateau".into());
    assert_eq!(
        CalSetup::new(&other).unwrap().fingerprint,
        CalSetup::new(&sc).unwrap().fingerprint
    );
    // an unknown quantity is refused at the scenario check, naming the key
    let text = feeder_model::scenario::BUILTINS[1].text.replace(
        "calibration_match = \"target-load\"",
        "calibration_match = \"mean\"",
    );
    let e = Scenario::from_toml(&text, feeder_model::scenario::Origin::Builtin("bad.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("dem.calibration_match") && e.contains("target-load"),
        "{e}"
    );
}

/// The runs of a stored calibration file merged for `setup`, and the (s, force, SE)
/// points of the pooled ones for `matched`.
fn stored_points(
    setup: &CalSetup,
    path: &Path,
    matched: Matched,
) -> (Merged, Vec<(f64, f64, f64)>) {
    let src = read_runs(path, &setup.path.base, true).unwrap();
    let m = merge_runs(&[src], &setup.fingerprint, &setup.path, None, matched);
    let pts = m.pooled.iter().filter_map(|r| r.point(matched)).collect();
    (m, pts)
}

#[test]
fn the_shipped_calibration_is_within_2_percent_at_the_target_load() {
    crate::test_support::workspace_cwd();
    // models/dem_calibration.toml as shipped: the default's runs (held-steel path, Method
    // 2's load) pool at the target load, their line's F(s*) has an SE within ± 2 % of the
    // site's 90.89 kN (the target), and the file's friction is that line's s*
    let sc = Scenario::default_builtin().unwrap();
    let setup = CalSetup::new(&sc).unwrap();
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../models")
        .join(super::super::CALIBRATION_FILE);
    let (m, pts) = stored_points(&setup, &path, Matched::TargetLoad);
    assert!(m.pooled.len() >= 4, "{:?}", m.skipped);
    assert_eq!(pts.len(), m.pooled.len());
    let l = adopted_line(&pts, TARGET_SHEAR_KN).unwrap();
    assert!(l.shear_se_kn <= 0.02 * TARGET_SHEAR_KN, "{l:?}");
    let f = read_calibration(&path).unwrap();
    let base = setup.path.base;
    assert!(
        (f.mu_s_coal_steel - base.mu_s_coal_steel * l.s_star).abs() < 1e-3,
        "{f:?} vs s* {}",
        l.s_star
    );
    // the held coefficients are the base's
    assert_eq!(f.mu_s_coal_coal, base.mu_s_coal_coal);
    assert_eq!(f.mu_s_coal_rubber, base.mu_s_coal_rubber);
    assert_eq!(f.mu_r, base.mu_r);
    // and the default scenario reads that friction
    let st = DemSettings::from_scenario(&sc).unwrap();
    assert_eq!(st.friction, f);
}

#[test]
fn the_stored_calibration_file_still_parses_and_pools() {
    // the calibration file of the default before the fine-layer default: 8 runs of fingerprint
    // 29c1f91f004ec26e (the default mode's, unchanged by the new record fields and flags)
    let sc = archived_default();
    let setup = CalSetup::new(&sc).unwrap();
    assert_eq!(setup.fingerprint.hash, "29c1f91f004ec26e");
    let path = archived_default_dir().join(super::super::CALIBRATION_FILE);
    let (m, pts) = stored_points(&setup, &path, Matched::Plateau);
    assert!(m.pooled.len() >= 8, "{:?}", m.skipped);
    let l = adopted_line(&pts, TARGET_SHEAR_KN).unwrap();
    // s* of the stored fit (2.6018 ± 0.0282)
    assert!((l.s_star - 2.6018).abs() < 0.03, "{}", l.s_star);
}

#[test]
fn phi_hat_is_the_line_through_the_runs_or_their_mean() {
    assert_eq!(phi_hat(&[], 1.0), None);
    // one run: its φ at every s
    assert_eq!(phi_hat(&[(1.0, 0.5)], 2.6), Some(0.5));
    // replicates at one s: their mean, no line
    let m = phi_hat(&[(2.6, 0.48), (2.6, 0.50)], 1.0).unwrap();
    assert!((m - 0.49).abs() < 1e-12);
    // two runs close together in s: their mean, not a noise-dominated line
    let close = phi_hat(&[(1.80, 0.5104), (1.8446, 0.5000)], 1.0).unwrap();
    assert!((close - 0.5052).abs() < 1e-12, "{close}");
    // two s: the line through them, inter- and extrapolated
    let two = [(1.0, 0.5), (2.0, 0.6)];
    assert!((phi_hat(&two, 1.5).unwrap() - 0.55).abs() < 1e-12);
    assert!((phi_hat(&two, 3.0).unwrap() - 0.7).abs() < 1e-12);
    // the measured streams at ρp 1357: 727 (s 1), 698 (s 1.8), 666 kg/m³ (s 2.6); the
    // least-squares line passes through the mean (1.8, 697/1357) with slope
    // (666 − 727)/1.6 per unit s
    let meas: Vec<(f64, f64)> = [(1.0, 727.0), (1.8, 698.0), (2.6, 666.0)]
        .iter()
        .map(|&(s, q)| (s, q / 1357.0))
        .collect();
    let at18 = phi_hat(&meas, 1.8).unwrap();
    assert!((at18 * 1357.0 - 697.0).abs() < 1e-9, "{}", at18 * 1357.0);
    let at15 = phi_hat(&meas, 1.5).unwrap();
    let want15 = 697.0 - 0.3 * (666.0 - 727.0) / 1.6;
    assert!((at15 * 1357.0 - want15).abs() < 1e-9);
    // ρp = 860 / φ̂: at s 1.8, 860 × 1357 / 697 = 1674.3 kg/m³, to the 0.1 of rounding
    let rho = stream_matched_density(860.0, Some(at18), 1357.0).unwrap();
    assert!((rho - 860.0 * 1357.0 / 697.0).abs() <= 0.05, "{rho}");
    assert_eq!(rho, (rho * 10.0).round() / 10.0);
    // no run yet: the scenario's own ρp
    assert_eq!(stream_matched_density(860.0, None, 1357.0).unwrap(), 1357.0);
    // a packing fraction no sphere stream has: refused, naming the flag
    for bad in [0.1, 0.0, -0.5, f64::NAN, 2.0] {
        let e = stream_matched_density(860.0, Some(bad), 1357.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("--match-stream-density") && e.contains("ρp"),
            "{e}"
        );
    }
    // the points of records: both densities needed
    let base = Friction::default();
    let fp = test_fingerprint(1e8);
    let mut a = rec(&base, &fp, 2.6, 91.0, 2.0);
    let b = a.clone();
    a.particle_density_kg_m3 = Some(1357.0);
    a.stream_density_kg_m3 = Some(666.0);
    let mut c = b.clone();
    c.particle_density_kg_m3 = Some(1357.0);
    assert_eq!(phi_points(&[a, b, c]), vec![(2.6, 666.0 / 1357.0)]);
}

#[test]
fn stream_matching_has_its_own_fingerprint() {
    let sc = archived_default();
    let d = CalSetup::new(&sc).unwrap();
    let m = CalSetup::with_mode(&sc, true).unwrap();
    // the default mode is the one of the stored runs
    assert_eq!(d.fingerprint.hash, "29c1f91f004ec26e");
    assert!(!d.fingerprint.is_stream_matched());
    assert!(!d.fingerprint.fields.contains_key(STREAM_MATCH_FIELD));
    // the mode: marked, no ρp field, another hash, and the diff names the mark
    assert!(m.match_stream_density && m.fingerprint.is_stream_matched());
    assert_eq!(m.fingerprint.fields[STREAM_MATCH_FIELD], "true");
    assert!(!m.fingerprint.fields.contains_key("particle_density_kg_m3"));
    assert_ne!(m.fingerprint.hash, d.fingerprint.hash);
    assert_eq!(m.fingerprint.hash, hash_fields(&m.fingerprint.fields));
    let diff = settings_diff(&d.fingerprint.fields, &m.fingerprint.fields);
    assert!(diff.contains(STREAM_MATCH_FIELD), "{diff}");
    // the runs' ρp does not change the mode's fingerprint (it does the default mode's)
    let t = &d.times;
    let fp = |st: &DemSettings| fingerprint(st, d.law.as_ref(), t, &d.path);
    let st = run_settings(&d.settings, &Friction::default(), t);
    let mut r = st.clone();
    r.particle_density_kg_m3 = Some(1674.3);
    assert_ne!(fp(&r).hash, fp(&st).hash);
    assert_eq!(
        fp(&r).with_stream_matching().hash,
        fp(&st).with_stream_matching().hash
    );
    assert_eq!(fp(&st).with_stream_matching(), m.fingerprint);
    // a default-mode run is skipped by the mode, and the reason names the mark
    let run = rec(&d.path.base, &d.fingerprint, 2.6, 91.0, 2.0);
    let mut src = source("f", vec![run], true);
    src.fingerprints
        .insert(d.fingerprint.hash.clone(), d.fingerprint.fields.clone());
    let mm = merge_runs(&[src], &m.fingerprint, &m.path, None, Matched::Plateau);
    assert_eq!(mm.pooled.len(), 0);
    assert!(
        mm.skipped[0].1.skipped_because.contains(STREAM_MATCH_FIELD),
        "{}",
        mm.skipped[0].1.skipped_because
    );
}

#[test]
fn fills_at_one_scale_and_two_densities_are_two_fills() {
    let base = Friction::default();
    let fr = scaled(&base, 2.6);
    // no ρp: the identity every stored run has
    assert_eq!(fill_identity(&fr, DEFAULT_FILL_SEED, None), fill_seed(&fr));
    let p1 = fill_identity(&fr, DEFAULT_FILL_SEED, Some(1600.0));
    let p2 = fill_identity(&fr, DEFAULT_FILL_SEED, Some(1610.0));
    assert_ne!(p1, fill_seed(&fr));
    assert_ne!(p1, p2);
    // ρp is rounded to the 0.1 kg/m³ the runs use
    assert_eq!(p1, fill_identity(&fr, DEFAULT_FILL_SEED, Some(1600.04)));
    // a new run refuses the same s and ρp, not the same s at another ρp
    let used: BTreeSet<String> = [p1.clone()].into();
    assert!(check_new_seed(&fr, &used, DEFAULT_FILL_SEED, Some(1600.0)).is_err());
    assert!(check_new_seed(&fr, &used, DEFAULT_FILL_SEED, Some(1610.0)).is_ok());
    assert!(check_new_seed(&fr, &used, DEFAULT_FILL_SEED, None).is_ok());
    assert_eq!(
        unused_scale(2.6, &base.into(), &used, DEFAULT_FILL_SEED, &|_| Some(
            1610.0
        )),
        Some(2.6)
    );
    assert_eq!(
        unused_scale(2.6, &base.into(), &used, DEFAULT_FILL_SEED, &|_| Some(
            1600.0
        )),
        Some(2.6 + SEED_NUDGE)
    );
    // in the mode two records at s 2.6 with different ρp pool, the same ρp twice not
    let fp = test_fingerprint(1e8).with_stream_matching();
    let at = |rho: f64, f: f64| {
        let mut r = rec(&base, &fp, 2.6, f, 2.0);
        r.particle_density_kg_m3 = Some(rho);
        r.stream_density_kg_m3 = Some(0.52 * rho);
        r.fill_seed = fill_identity(&fr, DEFAULT_FILL_SEED, Some(rho));
        r
    };
    let m = merge_runs(
        &[source(
            "f",
            vec![at(1600.0, 91.0), at(1610.0, 92.0), at(1600.0, 89.0)],
            true,
        )],
        &fp,
        &base.into(),
        None,
        Matched::Plateau,
    );
    assert_eq!(m.pooled.len(), 2, "{:?}", m.skipped);
    assert!(m.skipped[0].1.skipped_because.contains("already used"));
    // a record whose identity lacks its ρp, or without densities, is refused in the mode
    let mut bare = at(1620.0, 90.0);
    bare.fill_seed = fill_seed(&fr);
    let mut none = at(1630.0, 90.0);
    none.stream_density_kg_m3 = None;
    let m = merge_runs(
        &[source("f", vec![bare, none], true)],
        &fp,
        &base.into(),
        None,
        Matched::Plateau,
    );
    assert_eq!(m.pooled.len(), 0);
    assert!(m.skipped[0].1.skipped_because.contains("does not belong"));
    assert!(m.skipped[1].1.skipped_because.contains("stream density"));
    // a new run's record carries the identity with its ρp in the mode, without it else
    let mut r = CalRun {
        purpose: "search",
        scale: 2.6,
        friction: fr,
        shear_kn: 91.0,
        shear_se_kn: 2.0,
        peak_kn: 130.0,
        belt_load_kn: 0.0,
        outlet_load_kn: 0.0,
        outlet_target_kn: f64::NAN,
        fx_walls_kn: [0.0; 3],
        gate_flow_tph: 0.0,
        particle_density_kg_m3: 1600.0,
        stream_density_kg_m3: 832.0,
        settle: Settle::default(),
        fill_cached: false,
        wall_s: 0.0,
        generator_seed: DEFAULT_FILL_SEED,
        stream_matched: true,
    };
    assert_eq!(record_of(&r, &fp.hash, "t").fill_seed, p1);
    r.stream_matched = false;
    assert_eq!(record_of(&r, &fp.hash, "t").fill_seed, fill_seed(&fr));
}

/// A `--match-stream-density` record at s with shear F ± se, ρp and stream density q.
fn matched_rec(fp: &Fingerprint, s: f64, f: f64, se: f64, rho: f64, q: f64) -> RunRecord {
    let base = Friction::default();
    let mut r = rec(&base, fp, s, f, se);
    r.particle_density_kg_m3 = Some(rho);
    r.stream_density_kg_m3 = Some(q);
    r.fill_seed = fill_identity(&scaled(&base, s), DEFAULT_FILL_SEED, Some(rho));
    r
}

#[test]
fn stream_matched_refit_fits_rho_p_and_checks_the_stream() {
    // the single path of the default before the fine-layer default (nothing held)
    let sc = archived_default();
    let setup = CalSetup::with_mode(&sc, true).unwrap();
    assert_eq!(setup.site_density_kg_m3, 860.0);
    let fp = setup.fingerprint.clone();
    // F = 90.89 + 40 (s − 2.6) kN (SE 0.5), φ = 0.52 − 0.04 (s − 2.6), each run at
    // ρp 1650: the stream at s 2.6 is 0.52 × 1650 = 858 kg/m³ (−0.2 %)
    let prior: Vec<RunRecord> = [2.4, 2.6, 2.8]
        .iter()
        .map(|&s| {
            let phi = 0.52 - 0.04 * (s - 2.6);
            matched_rec(
                &fp,
                s,
                TARGET_SHEAR_KN + 40.0 * (s - 2.6),
                0.5,
                1650.0,
                phi * 1650.0,
            )
        })
        .collect();
    let m = merge_runs(
        &[source("f", prior.clone(), true)],
        &fp,
        &setup.path,
        None,
        Matched::Plateau,
    );
    assert_eq!(m.pooled.len(), 3, "{:?}", m.skipped);
    let opts = SearchOptions::default();
    let dir = tempfile::tempdir().unwrap();
    let run = |prior: &[RunRecord]| {
        calibrate(
            &setup,
            dir.path(),
            &opts,
            prior,
            &BTreeSet::new(),
            &mut |_| {},
            &mut vec![],
        )
        .unwrap()
    };
    let c = run(&m.pooled);
    assert!((c.scale - 2.6).abs() < 1e-9, "{}", c.scale);
    // ρp = 860 / 0.52 = 1653.8 kg/m³
    let rho = c.particle_density_kg_m3.unwrap();
    assert!((rho - 860.0 / 0.52).abs() <= 0.05, "{rho}");
    let sm = c.stream_match.unwrap();
    assert_eq!(sm.runs, 3);
    assert!((sm.packing_fraction - 0.52).abs() < 1e-9);
    assert!(sm.nearest_run.is_some_and(|p| p.0 == 2.6));
    assert!(sm.within_tolerance && c.within_tolerance);
    // the run nearest s* streaming 5 % light: the shear alone no longer calibrates
    let mut light = m.pooled.clone();
    light[1].stream_density_kg_m3 = Some(0.95 * 860.0);
    let c2 = run(&light);
    assert!(!c2.stream_match.unwrap().within_tolerance);
    assert!(!c2.within_tolerance);
    // the default mode fits no ρp from the same runs
    let d = CalSetup::new(&sc).unwrap();
    let c3 = calibrate(
        &d,
        dir.path(),
        &opts,
        &m.pooled,
        &BTreeSet::new(),
        &mut |_| {},
        &mut vec![],
    )
    .unwrap();
    assert!(c3.particle_density_kg_m3.is_none() && c3.stream_match.is_none());
    // written: ρp and the target in the file and its note, read back with the friction
    let path = dir.path().join("dem_calibration.toml");
    let mut fps = BTreeMap::new();
    fps.insert(fp.hash.clone(), fp.fields.clone());
    write_calibration(&path, &c, "test", &m.keep, &fps).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(
        text.contains("stream_density_target_kg_m3 = 860.0"),
        "{text}"
    );
    assert!(text.contains("--match-stream-density"), "{text}");
    let (fr, back) = read_calibration_values(&path).unwrap();
    assert_eq!(back, Some(rho));
    assert!((fr.mu_s_coal_coal - 0.55 * 2.6).abs() <= 0.5e-4);
    assert_eq!(
        read_runs(&path, &setup.path.base, true).unwrap().records,
        m.keep
    );
    // the default mode's file has neither key
    write_calibration(&path, &c3, "test", &m.keep, &fps).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let head = text.split("[[run]]").next().unwrap();
    assert!(!head.contains("density"), "{head}");
    assert_eq!(read_calibration_values(&path).unwrap().1, None);
}

#[test]
fn a_calibrated_rho_p_reaches_the_dem_settings() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = |text: &str| {
        Scenario::from_toml(
            text,
            feeder_model::scenario::Origin::File(dir.path().join("cv014.toml")),
        )
        .unwrap()
    };
    let cv014 = feeder_model::scenario::BUILTINS[1].text;
    assert!(cv014.contains("calibration_file = \"dem_calibration.toml\""));
    let sc = scenario(cv014);
    let cal = dir.path().join(super::super::CALIBRATION_FILE);
    let file = |rho: Option<f64>| {
        let f = CalibrationFile {
            mu_s_coal_coal: 0.825,
            mu_s_coal_steel: 0.675,
            mu_s_coal_rubber: 0.9,
            mu_r: 0.225,
            particle_density_kg_m3: rho,
            ..Default::default()
        };
        std::fs::write(&cal, toml::to_string(&f).unwrap()).unwrap();
    };
    // a file without ρp: the friction only, ρp the scenario's (its stated 1662.5)
    file(None);
    let st = DemSettings::from_scenario(&sc).unwrap();
    assert_eq!(st.friction.mu_s_coal_coal, 0.825);
    assert_eq!(st.particle_density_kg_m3, Some(1662.5));
    assert_eq!(st.coal_density_kg_m3(), 1662.5);
    let before = CalSetup::new(&sc).unwrap().fingerprint;
    // with ρp: both applied
    file(Some(1647.3));
    let st = DemSettings::from_scenario(&sc).unwrap();
    assert_eq!(st.friction.mu_r, 0.225);
    assert_eq!(st.particle_density_kg_m3, Some(1647.3));
    assert!(
        st.friction_source.contains("1647.3"),
        "{}",
        st.friction_source
    );
    // a calibration is made at the scenario's own ρp: the default-mode fingerprint does
    // not follow the file
    let setup = CalSetup::new(&sc).unwrap();
    assert_eq!(setup.settings.particle_density_kg_m3, Some(1662.5));
    assert_eq!(setup.fingerprint, before);
    // a scenario that switches the calibration file off keeps its own ρp and friction
    assert!(cv014.contains("particle_density_kg_m3 = 1662.5"));
    let off = scenario(
        &cv014
            .replace(
                "calibration_file = \"dem_calibration.toml\"",
                "calibration_file = \"\"",
            )
            .replace(
                "particle_density_kg_m3 = 1662.5",
                "particle_density_kg_m3 = 1500.0",
            ),
    );
    let st = DemSettings::from_scenario(&off).unwrap();
    assert_eq!(st.particle_density_kg_m3, Some(1500.0));
    let own = Friction {
        mu_s_coal_coal: 1.155,
        mu_s_coal_steel: 0.35,
        mu_s_coal_rubber: 1.26,
        mu_r: 0.315,
    };
    assert_eq!(st.friction, own);
    // a ρp no coal has is refused, naming the key and the file
    file(Some(50.0));
    let e = DemSettings::from_scenario(&sc).unwrap_err().to_string();
    assert!(
        e.contains("particle_density_kg_m3") && e.contains("dem_calibration.toml"),
        "{e}"
    );
}

#[test]
fn predictions_carry_the_particle_model_not_the_geometry() {
    crate::test_support::workspace_cwd();
    let t = |file: &str| Scenario::builtin(file).unwrap().dem.unwrap();
    let (cv013, cv014, cv404) = (
        t("models/cv013_before.toml"),
        t("models/cv014.toml"),
        t("models/cv404.toml"),
    );
    let fr = scaled(&Friction::default(), 2.6);
    // the default scenario: the three builtins share the particle model, nothing changes
    // but the friction and the calibration file
    for own in [&cv013, &cv014, &cv404] {
        let (d, diff) = prediction_dem(&cv014, &fr, None, own);
        assert!(diff.is_empty(), "{diff:?}");
        assert_eq!(d.mu_s_coal_coal, Some(fr.mu_s_coal_coal));
        assert_eq!(d.mu_r, Some(fr.mu_r));
        assert_eq!(d.calibration_file.as_deref(), Some(""));
        let mut rest = d.clone();
        rest.mu_s_coal_coal = own.mu_s_coal_coal;
        rest.mu_s_coal_steel = own.mu_s_coal_steel;
        rest.mu_s_coal_rubber = own.mu_s_coal_rubber;
        rest.mu_r = own.mu_r;
        rest.calibration_file = own.calibration_file.clone();
        assert_eq!(&rest, own);
    }
    // an experiment's particle model (fine spheres through the slice, resupply, its ρp)
    // reaches CV013, whose geometry stays its own
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../tests/fixtures/cv014_fine_s1.8_resupply_stream_matched.toml"),
    )
    .unwrap();
    let exp = toml::from_str::<toml::Table>(&text).unwrap()["dem"].clone();
    let exp: DemTable = exp.try_into().unwrap();
    assert_eq!(exp.fine_layer_m, Some(3.0));
    // (the built-ins share its fine layer and resupply since the fine-layer default; its Δt and ρp
    // are its own)
    let (d, diff) = prediction_dem(&exp, &fr, None, &cv013);
    assert_eq!(d.fine_layer_m, Some(3.0));
    assert_eq!(d.resupply, Some(true));
    assert_eq!(d.particle_density_kg_m3, Some(1684.0));
    assert_eq!(d.time_step_fraction, Some(0.15));
    assert_eq!(d.modification_length_m, cv013.modification_length_m);
    assert_eq!(d.downstream_skirt_height_m, cv013.downstream_skirt_height_m);
    assert_eq!(d.unmodified_side_height_m, cv013.unmodified_side_height_m);
    assert_eq!(
        diff,
        [
            "time_step_fraction 0.2 → 0.15",
            "particle_density_kg_m3 1662.5 → 1684.0"
        ],
    );
    // an archived particle model (coarse spheres above 0.3 m, no resupply) likewise
    let old = archived_default().dem.unwrap();
    let (d, diff) = prediction_dem(&old, &fr, None, &cv013);
    assert_eq!((d.fine_layer_m, d.resupply), (Some(0.3), None));
    assert!(
        diff.contains(&"fine_layer_m 3.0 → 0.3".to_string()),
        "{diff:?}"
    );
    assert!(
        diff.contains(&"resupply true → (default)".to_string()),
        "{diff:?}"
    );
    // a calibrated ρp replaces the scenario's
    let (d, diff) = prediction_dem(&exp, &fr, Some(1647.3), &cv404);
    assert_eq!(d.particle_density_kg_m3, Some(1647.3));
    assert!(diff.contains(&"particle_density_kg_m3 1662.5 → 1647.3".to_string()));
    let (d, _) = prediction_dem(&cv014, &fr, Some(1647.3), &cv404);
    assert_eq!(d.particle_density_kg_m3, Some(1647.3));
    // every key of the list is carried: a calibrated table differing in that key alone
    // gives exactly that key, and the feeder takes its value
    for &k in PARTICLE_MODEL_KEYS {
        let mut v = serde_json::to_value(&cv014).unwrap();
        let x = &mut v[k];
        *x = match x.take() {
            serde_json::Value::Number(n) => (n.as_f64().unwrap() * 1.1).into(),
            serde_json::Value::String(_) => "other".into(),
            serde_json::Value::Bool(b) => (!b).into(),
            _ if k == "resupply" || k == "fill_top_up" => true.into(),
            _ => 1500.0.into(),
        };
        let from: DemTable = serde_json::from_value(v.clone()).unwrap();
        let (d, diff) = prediction_dem(&from, &fr, None, &cv014);
        assert_eq!(diff.len(), 1, "{k}: {diff:?}");
        assert!(diff[0].starts_with(&format!("{k} ")), "{k}: {diff:?}");
        assert_eq!(serde_json::to_value(&d).unwrap()[k], v[k], "{k}");
    }
}

#[test]
fn max_runs_0_refits_the_stored_runs_in_the_default_mode_only() {
    // `feeder calibrate SCENARIO --max-runs 0 --no-capacities` on a copy of the default
    // before the fine-layer default and its calibration file: no DEM run; the default
    // mode pools the 8 stored runs, --match-stream-density pools none of them and leaves
    // the file as it is
    let dir = tempfile::tempdir().unwrap();
    let root = archived_default_dir();
    let scen = dir.path().join("cv014.toml");
    std::fs::copy(root.join("cv014.toml"), &scen).unwrap();
    let cal = dir.path().join(super::super::CALIBRATION_FILE);
    std::fs::copy(root.join(super::super::CALIBRATION_FILE), &cal).unwrap();
    let args = |m: bool| CalibrateArgs {
        scenario: Some(scen.clone()),
        out_dir: Some(dir.path().join("out")),
        max_runs: 0,
        skip_capacities: true,
        match_stream_density: m,
        ..Default::default()
    };
    let mut out = vec![];
    cli(&args(true), &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    assert!(text.contains("earlier runs: 0 merged, 8 skipped"), "{text}");
    assert!(
        text.contains("match_stream_density (not recorded) → true"),
        "{text}"
    );
    assert!(
        text.contains("no ρp fitted") && text.contains("left as it is"),
        "{text}"
    );
    assert_eq!(
        std::fs::read(&cal).unwrap(),
        std::fs::read(root.join(super::super::CALIBRATION_FILE)).unwrap()
    );
    let mut out = vec![];
    cli(&args(false), &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    assert!(text.contains("earlier runs: 8 merged, 0 skipped"), "{text}");
    let f = read_calibration(&cal).unwrap();
    // s* 2.6018 of the stored fit: μs coal-coal 0.55 × 2.6018
    assert!((f.mu_s_coal_coal - 1.431).abs() <= 1e-4, "{f:?}");
    let c: CalibrationFile = toml::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap();
    assert_eq!(c.particle_density_kg_m3, None);
    assert_eq!(c.run.iter().filter(|r| r.pooled).count(), 8);
}

#[test]
fn path_scales_every_coefficient() {
    let b = Friction::default();
    let f = scaled(&b, 2.0);
    assert_eq!(f.mu_s_coal_coal, 2.0 * b.mu_s_coal_coal);
    assert_eq!(f.mu_r, 2.0 * b.mu_r);
}

#[test]
fn a_held_coefficient_keeps_its_base_value_along_the_path() {
    let b = Friction {
        mu_s_coal_steel: 0.35,
        ..Friction::default()
    };
    let p = FrictionPath::new(b, &["mu_s_coal_steel".to_string()]).unwrap();
    let f = p.at(2.0);
    assert_eq!(f.mu_s_coal_coal, 1.1);
    assert_eq!(f.mu_s_coal_steel, 0.35);
    assert_eq!(f.mu_s_coal_rubber, 1.2);
    assert_eq!(f.mu_r, 0.3);
    assert_eq!(p.offset(&f, 2.0), 0.0);
    assert_eq!(p.scale_of(&f), 2.0);
    // the plain path's friction at the same s is off this path by the steel's (2 − 1)·0.35
    assert!((p.offset(&scaled(&b, 2.0), 2.0) - 0.35).abs() < 1e-12);
    // holding the coal–coal μs, the scale is read off the next coefficient
    let q = FrictionPath::new(b, &["mu_s_coal_coal".to_string()]).unwrap();
    assert_eq!(q.at(1.5).mu_s_coal_coal, 0.55);
    assert!((q.scale_of(&q.at(1.5)) - 1.5).abs() < 1e-12);
    let t = p.text();
    assert!(t.contains("mu_s_coal_steel 0.3500 held"), "{t}");
    assert!(!FrictionPath::from(b).text().contains("held"));
    // bad names, a name twice and all four held are errors naming the key
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    for (bad, why) in [
        (
            names(&["mu_s_coal_iron"]),
            "unknown coefficient \"mu_s_coal_iron\"",
        ),
        (names(&["mu_r", "mu_r"]), "\"mu_r\" named twice"),
        (names(&FRICTION_KEYS), "nothing to fit"),
    ] {
        let e = FrictionPath::new(b, &bad).unwrap_err().to_string();
        assert!(
            e.contains("[dem] calibration_held") && e.contains(why),
            "{e}"
        );
    }
}

#[test]
fn a_held_path_has_its_own_fingerprint_and_pools_only_its_own_runs() {
    // from the single path of the default before the fine-layer default (nothing held)
    let sc = archived_default();
    let plain = CalSetup::new(&sc).unwrap();
    let mut held_sc = sc.clone();
    held_sc.dem.as_mut().unwrap().calibration_held = Some(vec!["mu_s_coal_steel".into()]);
    let held = CalSetup::new(&held_sc).unwrap();
    assert_eq!(held.path.held, [false, true, false, false]);
    assert_ne!(held.fingerprint.hash, plain.fingerprint.hash);
    assert_eq!(held.fingerprint.fields["path.held"], "mu_s_coal_steel");
    assert!(!plain.fingerprint.fields.contains_key("path.held"));
    // a run at s 2.6 on the held path pools; the same s with the steel scaled does not
    let on = |fr: Friction, s: f64| {
        let mut r = rec(&held.path.base, &held.fingerprint, s, 91.0, 2.0);
        r.mu_s_coal_steel = round4(fr.mu_s_coal_steel);
        r.fill_seed = fill_seed(&fr);
        r
    };
    let good = on(held.path.at(2.6), 2.6);
    let bad = on(scaled(&held.path.base, 2.5), 2.5);
    let m = merge_runs(
        &[source("f", vec![good.clone(), bad], true)],
        &held.fingerprint,
        &held.path,
        None,
        Matched::Plateau,
    );
    assert_eq!(m.pooled.len(), 1);
    assert_eq!(m.pooled[0].scale, 2.6);
    assert_eq!(m.pooled[0].mu_s_coal_steel, held.path.base.mu_s_coal_steel);
    let why = &m.skipped[0].1.skipped_because;
    assert!(
        why.contains("not on the friction path") && why.contains("held"),
        "{why}"
    );
    // the scenario check names the key before any run
    held_sc.dem.as_mut().unwrap().calibration_held = Some(vec!["steel".into()]);
    let e = held_sc.dem.as_ref().unwrap().check().unwrap_err();
    assert_eq!(e.key, "dem.calibration_held");
    assert!(e.reason.contains("unknown coefficient"), "{}", e.reason);
}

#[test]
fn target_load_matches_the_shear_at_the_servo_target() {
    // shear = μE × load: a run whose servo delivers 95 % of its target load reads 95 %
    // of the shear at the target
    let (f, se) = Matched::TargetLoad
        .force(80.0, 2.0, None, Some((117.0, 123.0)))
        .unwrap();
    assert!((f / 123.0 - 80.0 / 117.0).abs() < 1e-12, "μE kept: {f}");
    assert!((se - 2.0 * 123.0 / 117.0).abs() < 1e-12);
    assert_eq!(
        Matched::Plateau.force(80.0, 2.0, None, None),
        Some((80.0, 2.0))
    );
    assert_eq!(Matched::Peak.force(80.0, 2.0, None, None), None);
    assert_eq!(
        Matched::Peak.force(80.0, 2.0, Some(120.0), None),
        Some((120.0, 2.0))
    );
    // no load, a NaN load (no outlet servo) or a zero load: nothing to match
    for load in [
        None,
        Some((f64::NAN, 123.0)),
        Some((117.0, f64::NAN)),
        Some((0.0, 1.0)),
    ] {
        assert_eq!(
            Matched::TargetLoad.force(80.0, 2.0, None, load),
            None,
            "{load:?}"
        );
    }
    for (t, m) in [
        ("plateau", Matched::Plateau),
        ("peak", Matched::Peak),
        ("target-load", Matched::TargetLoad),
    ] {
        assert_eq!(t.parse::<Matched>().unwrap(), m);
    }
    let e = "target".parse::<Matched>().unwrap_err();
    assert!(e.contains("plateau | peak | target-load"), "{e}");
}

#[test]
fn target_load_fit_removes_the_servo_error_from_the_friction() {
    // μE(s) = 0.60 + 0.05 s, target load 123.4 kN: the site's 90.89 kN is μE × 123.4 at
    // s = (90.89 / 123.4 − 0.60) / 0.05 = 2.7314. The servo delivers 93–97 % of its
    // target in the window: the raw plateau then crosses at a higher s, the shear at
    // the target load at the true one.
    let base = Friction::default();
    let fp = test_fingerprint(1e8);
    let target = 123.4;
    let recs: Vec<RunRecord> = [(2.0, 0.97), (2.5, 0.93), (3.0, 0.95), (3.5, 0.94)]
        .iter()
        .map(|&(s, frac)| {
            let load = frac * target;
            let mut r = rec(&base, &fp, s, (0.60 + 0.05 * s) * load, 1.5);
            r.outlet_load_kn = Some(load);
            r.outlet_target_kn = Some(target);
            r
        })
        .collect();
    let mut legacy = rec(&base, &fp, 2.8, 90.0, 1.5); // no load recorded
    legacy.fill_seed = "legacy".into();
    let mut all = recs.clone();
    all.push(legacy);
    let m = merge_runs(
        &[source("f", all, true)],
        &fp,
        &base.into(),
        None,
        Matched::TargetLoad,
    );
    assert_eq!(m.pooled.len(), 4);
    assert_eq!(m.skipped.len(), 1);
    assert!(
        m.skipped[0]
            .1
            .skipped_because
            .contains("--match target-load"),
        "{}",
        m.skipped[0].1.skipped_because
    );
    let pts: Vec<_> = m
        .pooled
        .iter()
        .filter_map(|r| r.point(Matched::TargetLoad))
        .collect();
    let fit = response_line(&pts, TARGET_SHEAR_KN).unwrap();
    let truth = (TARGET_SHEAR_KN / target - 0.60) / 0.05;
    assert!(
        (fit.s_star - truth).abs() < 1e-9,
        "{} vs {truth}",
        fit.s_star
    );
    let raw: Vec<_> = m
        .pooled
        .iter()
        .filter_map(|r| r.point(Matched::Plateau))
        .collect();
    let biased = response_line(&raw, TARGET_SHEAR_KN).unwrap();
    assert!(biased.s_star > truth + 0.5, "raw {}", biased.s_star);
}

#[test]
fn target_load_runs_refit_at_the_target_load_as_by_hand() {
    // the three coal–steel runs of lab/experiments/overburden_width/dem_calibration.toml
    // (μcs = 0.35 s; shear ± SE, load through the outlet in the window, target Vf =
    // pvod·BF·Lh 123.39 kN): the weighted line by hand gives μcs* 0.462 ± 0.052
    // (docs/dem-experiments.md)
    let target = 123.39;
    let pts: Vec<(f64, f64, f64)> = [
        (1.0, 82.59, 2.85, 119.4),
        (1.101, 83.79, 2.69, 115.2),
        (3.0, 104.94, 3.17, 116.1),
    ]
    .iter()
    .map(|&(s, f, se, load)| {
        let (g, e) = Matched::TargetLoad
            .force(f, se, None, Some((load, target)))
            .unwrap();
        (s, g, e)
    })
    .collect();
    let fit = response_line(&pts, TARGET_SHEAR_KN).unwrap();
    let mu = 0.35 * fit.s_star;
    assert!((mu - 0.462).abs() < 0.002, "μcs* {mu}");
    assert!(
        (0.35 * fit.s_star_se - 0.052).abs() < 0.002,
        "SE {}",
        0.35 * fit.s_star_se
    );
    assert!((fit.s_star - normal_equations_s_star(&pts, TARGET_SHEAR_KN)).abs() < 1e-9);
}

#[test]
fn calibrate_writes_the_file_the_scenario_reads() {
    crate::test_support::workspace_cwd();
    // `[dem] calibration_file` names the file the DEM reads its friction from: calibrate
    // writes that one; absent or "" (none read), dem_calibration.toml beside the scenario
    let mut sc = Scenario::default_builtin().unwrap();
    let name = |sc: &Scenario| {
        CalSetup::new(sc)
            .unwrap()
            .file
            .file_name()
            .unwrap()
            .to_string_lossy()
            .to_string()
    };
    let d = sc.dem.as_mut().unwrap();
    d.calibration_file = Some("dem_calibration_dt020.toml".into());
    assert_eq!(name(&sc), "dem_calibration_dt020.toml");
    assert_eq!(
        crate::calibration_path(&sc).unwrap(),
        CalSetup::new(&sc).unwrap().file
    );
    sc.dem.as_mut().unwrap().calibration_file = None;
    assert_eq!(name(&sc), super::super::CALIBRATION_FILE);
    sc.dem.as_mut().unwrap().calibration_file = Some(String::new());
    assert!(crate::calibration_path(&sc).is_none());
    assert_eq!(name(&sc), super::super::CALIBRATION_FILE);
}
