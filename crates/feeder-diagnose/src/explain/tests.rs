use super::*;
use crate::fit::{FitResult, Transform};
use crate::model::{Beyond, Side};
use feeder_model::recording::LoadMode;

/// The machine: one lognormal parameter `xm_scale` (median 1, σ_ln 0.1).
fn machine() -> Vec<Param> {
    vec![Param {
        name: "xm_scale".into(),
        lo: 0.6,
        hi: 1.6,
        start: 1.0,
        transform: Transform::Log,
        prior: PriorG::Gauss {
            mu: 0.0,
            sigma: 0.1,
        },
    }]
}

/// Catalogue: 0 an effect standing for `xm_scale` (either side), 1 and 2 plain ones.
fn catalogue() -> Vec<EffectInfo> {
    let plain = |name: &str| EffectInfo {
        name: name.into(),
        variant: String::new(),
        description: String::new(),
        params: vec![Param::uniform("a", 0.0, 1.0, 0.5)],
        modes: vec![LoadMode::Loaded],
        replaces: vec![],
        beyond: vec![],
    };
    let mut mag = plain("motor_magnetizing");
    mag.params = vec![Param::uniform("scale", 0.6, 1.6, 1.0)];
    mag.replaces = vec!["xm_scale".into()];
    mag.beyond = vec![Beyond {
        effect_param: "scale".into(),
        machine_param: "xm_scale".into(),
        side: Side::Either,
        machine_conflict_names: true,
    }];
    vec![mag, plain("breakaway_friction"), plain("meter_lag")]
}

/// A candidate of `set` with effect values `values` (σ `sigma` each, physical), the
/// machine `xm` (free unless an effect replaces it), −2 ln Z and held-out score.
/// The current's χ² against the noise is −2 ln Z, over 100 samples.
fn cand(set: &[usize], values: &[f64], sigma: f64, xm: f64, m2lnz: f64, cv: f64) -> Candidate {
    let cat = catalogue();
    let free: Vec<usize> = if set.contains(&0) { vec![] } else { vec![0] };
    let mut params = vec![Param::uniform("switch_on_s", 0.0, 1.0, 0.5)];
    let mut p = vec![0.5];
    for _ in &free {
        params.push(machine()[0].clone());
        p.push(xm);
    }
    for (&e, &v) in set.iter().zip(values) {
        params.push(cat[e].params[0].clone());
        p.push(v);
    }
    let k = p.len();
    let mut cov = DMatrix::zeros(k, k);
    for (j, q) in params.iter().enumerate() {
        // σ in each parameter's fit coordinate
        cov[(j, j)] = match q.transform {
            Transform::Log => (sigma / p[j]).powi(2),
            Transform::Linear => sigma * sigma,
        };
    }
    Candidate {
        set: set.to_vec(),
        fitted: Fitted {
            layout: Layout {
                free,
                effects: set.to_vec(),
            },
            params,
            fit: FitResult {
                params: p,
                residuals: vec![],
                chi2: 0.0,
                prior_chi2: 0.0,
                jac_g: DMatrix::zeros(0, k),
                evaluations: 0,
            },
            offset: 0.5,
            machine: vec![xm],
            effects: vec![],
        },
        score: Some(Score {
            chi2: 0.0,
            prior_chi2: 0.0,
            m2lnz,
            cv,
            cov_g: cov,
            noise_chi2: vec![(m2lnz, 100)],
        }),
        unresolved_hz: None,
    }
}

fn decide_on(cands: &[Candidate]) -> Decision {
    decide(cands, Thresholds::default(), &catalogue(), &machine())
}

#[test]
fn conflict_is_the_prior_predictive_distance() {
    // X_m at 0.70: ln 0.7 = −0.357 = −3.57 prior σ; data σ 0.007 (1 %) hardly widens it
    let c = cand(&[0], &[0.70], 0.007, 1.0, 0.0, 0.0);
    let (name, z) = conflict(&c, 0, &catalogue(), &machine()).unwrap();
    assert_eq!(name, "xm_scale");
    let expect = 0.7f64.ln() / (0.1f64.powi(2) + 0.01f64.powi(2)).sqrt();
    assert!((z - expect).abs() < 1e-9, "z {z} vs {expect}");
    // at the effect's own bound (0.6) it is no reading of X_m
    let at_bound = cand(&[0], &[0.6], 0.007, 1.0, 0.0, 0.0);
    assert!(conflict(&at_bound, 0, &catalogue(), &machine()).is_none());
    // the same estimate from data that barely know it (σ 0.2 = 29 %) is no conflict
    let vague = cand(&[0], &[0.70], 0.2, 1.0, 0.0, 0.0);
    let (_, z) = conflict(&vague, 0, &catalogue(), &machine()).unwrap();
    assert!(z.abs() < 1.5, "vague data: z {z}");
}

#[test]
fn a_weak_effect_beyond_its_prior_is_named_without_the_evidence() {
    // 2 ln B only 4 (the uniform prior's Occam factor), but X_m at −3.6 σ
    let cands = vec![
        cand(&[], &[], 0.0, 0.8, 100.0, 50.0),
        cand(&[0], &[0.70], 0.007, 1.0, 96.0, 45.0),
    ];
    let d = decide_on(&cands);
    assert!(d.accepted[1], "{d:?}");
    assert_eq!(d.chosen, Some(1));
    // within its prior (−1.5 σ) it needs the evidence, which it lacks
    let cands = vec![
        cand(&[], &[], 0.0, 0.9, 100.0, 50.0),
        cand(&[0], &[0.86], 0.007, 1.0, 96.0, 45.0),
    ];
    assert_eq!(decide_on(&cands).chosen, None);
    // beyond its prior but worse on the held-out blocks: not named
    let cands = vec![
        cand(&[], &[], 0.0, 0.8, 100.0, 50.0),
        cand(&[0], &[0.70], 0.007, 1.0, 96.0, 55.0),
    ];
    assert_eq!(decide_on(&cands).chosen, None);
    // the calibrated machine already moved X_m there: no gain, no loss — named
    let cands = vec![
        cand(&[], &[], 0.0, 0.70, 100.0, 50.0),
        cand(&[0], &[0.70], 0.007, 1.0, 100.0, 50.0),
    ];
    assert_eq!(decide_on(&cands).chosen, Some(1));
}

#[test]
fn the_calibrated_machines_own_conflict_names_a_specific_effect() {
    // the machine needs X_m at 0.70 (−3.57 σ); the effect refits it there but costs on
    // the held-out blocks (−10): the finding is the machine's reading
    let cands = |xm_machine: f64, xm_effect: f64| {
        vec![
            cand(&[], &[], 0.0, xm_machine, 100.0, 50.0),
            cand(&[0], &[xm_effect], 0.007, 1.0, 104.0, 60.0),
        ]
    };
    let d = decide_on(&cands(0.70, 0.70));
    assert_eq!(d.chosen, Some(1), "{d:?}");
    let (name, z) = machine_conflict(&cands(0.70, 0.70)[0], 0, &catalogue()).unwrap();
    assert_eq!(name, "xm_scale");
    assert!((z - 0.7f64.ln() / 0.1).abs() < 1e-9, "z {z}");
    // the machine within 3 σ (0.75: −2.9 σ): the effect needs its own case
    assert_eq!(decide_on(&cands(0.75, 0.70)).chosen, None);
    // a parameter not specific to the effect does not name it
    let mut cat = catalogue();
    cat[0].beyond[0].machine_conflict_names = false;
    let d = decide(&cands(0.70, 0.70), Thresholds::default(), &cat, &machine());
    assert_eq!(d.chosen, None);
    // the machine beyond its prior on the side the effect cannot take
    let mut cat = catalogue();
    cat[0].beyond[0].side = Side::Above;
    let d = decide(&cands(0.70, 0.70), Thresholds::default(), &cat, &machine());
    assert_eq!(d.chosen, None);
    // the machine at its hard bound (0.6) asks for another machine, not this effect
    assert!(machine_conflict(&cands(0.6, 0.70)[0], 0, &catalogue()).is_none());
}

#[test]
fn an_effect_read_on_the_wrong_side_of_its_prior_is_a_recalibration() {
    // an effect that can only lower X_m: strong evidence, a large share — but the data
    // put X_m above its prior centre, so it is X_m re-estimated, not the effect
    let mut cat = catalogue();
    cat[0].beyond[0].side = Side::Below;
    let decide_here = |xm: f64| {
        let cands = vec![
            cand(&[], &[], 0.0, 1.0, 1000.0, 500.0),
            cand(&[0], &[xm], 0.01, 1.0, 800.0, 400.0),
        ];
        decide(&cands, Thresholds::default(), &cat, &machine()).chosen
    };
    assert_eq!(decide_here(1.05), None);
    // 0.75: −2.9 prior σ, outside the 95 % range but short of a conflict — named by
    // its evidence
    assert_eq!(decide_here(0.75), Some(1));
}

#[test]
fn an_effect_within_its_priors_range_is_the_machine_as_installed() {
    // strong evidence, a large share, read on the effect's side — but X_m at 0.90
    // (−1.05 prior σ) is a value the data sheet allows: a calibration, not a fault
    let decide_here = |xm: f64| {
        let cands = vec![
            cand(&[], &[], 0.0, 1.0, 1000.0, 500.0),
            cand(&[0], &[xm], 0.01, 1.0, 800.0, 400.0),
        ];
        decide_on(&cands).chosen
    };
    assert_eq!(decide_here(0.90), None);
    assert_eq!(decide_here(1.10), None);
    // just outside the 95 % range (ln 0.81 = −2.1 σ) it is one
    assert_eq!(decide_here(0.81), Some(1));
    // the same as a second effect beside a right first one: not added
    let cands = vec![
        cand(&[], &[], 0.0, 1.0, 1000.0, 500.0),
        cand(&[2], &[0.5], 0.01, 1.0, 800.0, 400.0),
        cand(&[0], &[0.90], 0.01, 1.0, 990.0, 495.0),
        cand(&[2, 0], &[0.5, 0.90], 0.01, 1.0, 700.0, 350.0),
    ];
    let d = decide_on(&cands);
    assert!(!d.accepted[3], "{d:?}");
    assert_eq!(d.chosen, Some(1));
}

#[test]
fn an_effect_whose_mode_the_sampling_cannot_resolve_is_not_named() {
    // a 1 Hz mode: beyond the 0.5 Hz Nyquist frequency of 1 s means, within that of
    // 0.1 s samples (and at the Nyquist frequency itself it aliases)
    assert!(!resolves(1.0, 1.0));
    assert!(!resolves(0.5, 1.0));
    assert!(resolves(1.0, 0.1));
    // an effect that earns its place by evidence and share is not named when the mode
    // it adds lies beyond what the samples resolve
    let cands = |hz: Option<f64>| {
        let mut c = vec![
            cand(&[], &[], 0.0, 1.0, 1000.0, 500.0),
            cand(&[0], &[0.75], 0.01, 1.0, 800.0, 400.0),
        ];
        c[1].unresolved_hz = hz;
        c
    };
    assert_eq!(decide_on(&cands(None)).chosen, Some(1));
    let d = decide_on(&cands(Some(0.9)));
    assert_eq!(d.chosen, None, "{d:?}");
    assert!(!d.strong[1]);
}

#[test]
fn an_effect_at_an_end_of_its_range_is_not_named() {
    // breakaway friction (strength 0..1 in the test catalogue) fitted at 0: its gain is
    // the machine refitted, not the effect; at 1 the data want more than it can be
    let at = |e: usize, v: f64| {
        let cands = vec![
            cand(&[], &[], 0.0, 1.0, 1000.0, 500.0),
            cand(&[e], &[v], 0.01, 1.0, 800.0, 400.0),
        ];
        (
            at_bound(&cands[1], 0, &catalogue()),
            decide_on(&cands).chosen,
        )
    };
    assert_eq!(at(1, 0.0), (Some("a".to_string()), None));
    assert_eq!(at(1, 1.0), (Some("a".to_string()), None));
    assert_eq!(at(1, 0.3), (None, Some(1)));
    // the magnetizing scale at the catalogue's 0.6 floor: a strong reading of a value
    // no motor of the data sheet has is not one
    assert_eq!(at(0, 0.6), (Some("scale".to_string()), None));
    assert_eq!(at(0, 0.7), (None, Some(1)));
}

#[test]
fn share_is_taken_on_the_channel_where_the_effect_acts() {
    // two channels of 1000 samples: the current at the noise (excess 20 < 3√2000 = 134),
    // the speed 4000 above it; the effect takes 2000 of the speed's excess
    let mut cands = vec![
        cand(&[], &[], 0.0, 1.0, 0.0, 0.0),
        cand(&[1], &[0.5], 0.01, 1.0, 0.0, 0.0),
    ];
    cands[0].score.as_mut().unwrap().noise_chi2 = vec![(1020.0, 1000), (5000.0, 1000)];
    cands[1].score.as_mut().unwrap().noise_chi2 = vec![(1000.0, 1000), (3000.0, 1000)];
    assert!((share(&cands, 1, 0) - 0.5).abs() < 1e-12);
    // a channel at the noise never counts, however large its relative change
    cands[0].score.as_mut().unwrap().noise_chi2 = vec![(1100.0, 1000), (1000.0, 1000)];
    assert_eq!(share(&cands, 1, 0), 0.0);
    // nor does an improvement within the noise's scatter (100 < 134), however large a
    // part of a small excess it is
    cands[0].score.as_mut().unwrap().noise_chi2 = vec![(1300.0, 1000), (5000.0, 1000)];
    cands[1].score.as_mut().unwrap().noise_chi2 = vec![(1200.0, 1000), (5000.0, 1000)];
    assert_eq!(share(&cands, 1, 0), 0.0);
}

#[test]
fn a_pair_is_named_only_when_its_second_effect_is_needed() {
    // the pair of the best single (2) with 1 beats single 1 strongly but not single 2:
    // effect 1 adds nothing that 2 does not explain alone
    let cands = vec![
        cand(&[], &[], 0.0, 1.0, 1000.0, 500.0),
        cand(&[1], &[0.5], 0.01, 1.0, 900.0, 450.0),
        cand(&[2], &[0.5], 0.01, 1.0, 800.0, 400.0),
        cand(&[2, 1], &[0.5, 0.5], 0.01, 1.0, 797.0, 399.0),
    ];
    let d = decide_on(&cands);
    assert!(!d.accepted[3], "{d:?}");
    assert_eq!(d.chosen, Some(2));
    // with both needed the pair is the answer
    let mut cands = cands;
    cands[3] = cand(&[2, 1], &[0.5, 0.5], 0.01, 1.0, 600.0, 300.0);
    assert_eq!(decide_on(&cands).chosen, Some(3));
    // strong evidence over thousands of rows, but it removes 3 % of what the single
    // leaves above the noise: one law patching another's shape, not a second effect
    let cands = vec![
        cand(&[], &[], 0.0, 1.0, 10000.0, 5000.0),
        cand(&[2], &[0.5], 0.01, 1.0, 2000.0, 1000.0),
        cand(&[1], &[0.5], 0.01, 1.0, 9000.0, 4500.0),
        cand(&[2, 1], &[0.5, 0.5], 0.01, 1.0, 1950.0, 975.0),
    ];
    let d = decide_on(&cands);
    assert!(!d.accepted[3], "{d:?}");
    assert_eq!(d.chosen, Some(1));
}

#[test]
fn a_strong_single_at_a_bound_can_be_completed_by_a_pair() {
    // single 1 is strong but needs X_m at its bound (another machine), nothing else is
    // accepted; the pair with effect 2 frees the machine
    let pinned_xm = 0.6;
    let cands = vec![
        cand(&[], &[], 0.0, 1.0, 1000.0, 500.0),
        cand(&[1], &[0.5], 0.01, pinned_xm, 800.0, 400.0),
        cand(&[2], &[0.5], 0.01, 1.0, 995.0, 497.0),
        cand(&[1, 2], &[0.5, 0.5], 0.01, 1.0, 600.0, 300.0),
    ];
    assert!(!cands[1].admissible());
    let d = decide_on(&cands);
    assert!(d.strong[1] && !d.accepted[1], "{d:?}");
    assert_eq!(d.chosen, Some(3));
    // without the pair nothing is named
    let d = decide_on(&cands[..3]);
    assert_eq!(d.chosen, None);
}

#[test]
fn a_pin_the_calibrated_machine_already_has_bars_no_effect_the_machine_names() {
    // a second machine parameter, pinned at its upper bound 5 σ from its prior
    let j = Param {
        name: "j_kgm2".into(),
        lo: 0.0,
        hi: 5.0,
        start: 0.0,
        transform: Transform::Linear,
        prior: PriorG::Gauss {
            mu: 0.0,
            sigma: 1.0,
        },
    };
    let pin = |mut c: Candidate, pinned: bool| {
        c.fitted.params.push(j.clone());
        c.fitted.fit.params.push(if pinned { 5.0 } else { 1.0 });
        c
    };
    // the calibrated machine needs X_m at 0.70 (−3.57 σ) and j at its bound; the effect
    // that stands for X_m keeps the pin: the machine's reading is named
    let cands = vec![
        pin(cand(&[], &[], 0.0, 0.70, 100.0, 50.0), true),
        pin(cand(&[0], &[0.70], 0.007, 1.0, 100.0, 50.0), true),
    ];
    assert!(!cands[1].admissible() && cands[1].admissible_beside(&cands[0]));
    let d = decide_on(&cands);
    assert!(d.accepted[1], "{d:?}");
    assert_eq!(d.chosen, Some(1));
    // an effect the machine does not name, strong by evidence, still may not keep the pin
    let cands = vec![
        pin(cand(&[], &[], 0.0, 1.0, 1000.0, 500.0), true),
        pin(cand(&[1], &[0.5], 0.01, 1.0, 800.0, 400.0), true),
    ];
    let d = decide_on(&cands);
    assert!(d.strong[1] && !d.accepted[1], "{d:?}");
    // nor may the named effect add a pin the machine does not have
    let cands = vec![
        pin(cand(&[], &[], 0.0, 0.70, 100.0, 50.0), false),
        pin(cand(&[0], &[0.70], 0.007, 1.0, 100.0, 50.0), true),
    ];
    assert!(!cands[1].admissible_beside(&cands[0]));
    assert_eq!(decide_on(&cands).chosen, None);
}

#[test]
fn a_pin_the_machine_strains_towards_is_the_recordings() {
    // j: prior N(0, 1), hard range 0–5; the effect's fit pins it at 5 (+5 σ)
    let j = Param {
        name: "j_kgm2".into(),
        lo: 0.0,
        hi: 5.0,
        start: 0.0,
        transform: Transform::Linear,
        prior: PriorG::Gauss {
            mu: 0.0,
            sigma: 1.0,
        },
    };
    let with_j = |mut c: Candidate, v: f64| {
        c.fitted.params.push(j.clone());
        c.fitted.fit.params.push(v);
        c
    };
    let effect = with_j(cand(&[0], &[0.70], 0.007, 1.0, 100.0, 50.0), 5.0);
    // the calibrated machine already needs j at +3.5 σ: the effect carries it on to the bound
    let strained = with_j(cand(&[], &[], 0.0, 0.70, 100.0, 50.0), 3.5);
    assert!(!effect.admissible() && effect.admissible_beside(&strained));
    let d = decide_on(&[strained, effect.clone()]);
    assert_eq!(d.chosen, Some(1), "{d:?}");
    // within its prior (+2 σ), or beyond it on the other side: the pin is the effect's own
    for v in [2.0, -3.5] {
        let machine = with_j(cand(&[], &[], 0.0, 0.70, 100.0, 50.0), v);
        assert!(!effect.admissible_beside(&machine), "machine j {v}");
        assert_eq!(decide_on(&[machine, effect.clone()]).chosen, None);
    }
}

#[test]
fn a_machine_pinned_on_the_effects_side_names_an_effect_that_reads_beyond_its_prior() {
    // the effect reaches further than the machine: X_m scale 0.4–1.6, the machine's 0.6–1.6
    let mut cat = catalogue();
    cat[0].params = vec![Param::uniform("scale", 0.4, 1.6, 1.0)];
    let decide_here = |xm_effect: f64| {
        // the machine pinned at 0.6 (−5.1 σ); the effect fits no better and loses 5 on the
        // held-out blocks (beyond the tolerance of its own conflict): only the machine's
        // reading can name it
        let cands = vec![
            cand(&[], &[], 0.0, 0.6, 100.0, 50.0),
            cand(&[0], &[xm_effect], 0.007, 1.0, 100.0, 55.0),
        ];
        let reading = machine_reading(&cands, 1, &cat, &machine());
        (
            reading,
            decide(&cands, Thresholds::default(), &cat, &machine()).chosen,
        )
    };
    // past the machine's bound, or short of it (0.7: −3.6 σ, the effect's own source of the
    // deviation standing in for part of it): the machine's pin and the effect are one reading
    for xm in [0.5, 0.7] {
        let (reading, chosen) = decide_here(xm);
        let (name, z) = reading.unwrap();
        assert_eq!(name, "xm_scale");
        assert!((z - 0.6f64.ln() / 0.1).abs() < 1e-9, "z at the pin {z}");
        assert_eq!(chosen, Some(1), "effect at {xm}");
    }
    // within 3 σ of its prior (0.8: −2.2 σ) the effect does not say what the pin asks for
    assert_eq!(decide_here(0.8), (None, None));
    // at its own bound it reads nothing
    assert_eq!(decide_here(0.4), (None, None));
}
