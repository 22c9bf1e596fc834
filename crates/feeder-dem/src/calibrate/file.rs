//! The calibration file `models/dem_calibration.toml`: its format, the run records and
//! their settings fingerprint, the legacy table's conversion, merging earlier runs.

use super::*;

/// The calibration file: the friction values, how they were found, and every run behind
/// them.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    /// Coal–coal μs.
    pub mu_s_coal_coal: f64,
    /// Coal–steel μs.
    pub mu_s_coal_steel: f64,
    /// Coal–rubber μs.
    pub mu_s_coal_rubber: f64,
    /// Rolling friction μr.
    pub mu_r: f64,
    /// Fitted scale s* on the base friction (μ = s* × base), when written by a pooled fit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f64>,
    /// Standard error of s*.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale_se: Option<f64>,
    /// Particle (solid) density ρp fitted with the friction by `feeder calibrate
    /// --match-stream-density` (ρ_site / φ̂(s*)) \[kg/m³\]: applied with the friction
    /// wherever this file is read (`[dem] calibration_file`). Absent: ρp stays the
    /// scenario's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub particle_density_kg_m3: Option<f64>,
    /// The site's stream bulk density that ρp was matched to \[kg/m³\] (information only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stream_density_target_kg_m3: Option<f64>,
    /// Free text: target, achieved value, runs.
    #[serde(default)]
    pub note: String,
    /// Older files: every run as [μs coal–coal, μs coal–steel, μs coal–rubber, μr, shear kN,
    /// its standard error kN, wall time s] (no settings fingerprint, no fill seed). Read and
    /// converted to [`RunRecord`]s; never written.
    #[serde(default, skip_serializing)]
    pub runs: Vec<Vec<f64>>,
    /// Every run (old and new), one table each.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub run: Vec<RunRecord>,
    /// The model settings behind each fingerprint the runs name (field → value), so that a
    /// skipped run can be told apart by field.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub fingerprints: BTreeMap<String, BTreeMap<String, String>>,
}

/// One calibration run as stored in the calibration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunRecord {
    /// Scale s on the base friction (μ = s × base).
    pub scale: f64,
    /// Coal–coal μs.
    pub mu_s_coal_coal: f64,
    /// Coal–steel μs.
    pub mu_s_coal_steel: f64,
    /// Coal–rubber μs.
    pub mu_s_coal_rubber: f64,
    /// Rolling friction μr.
    pub mu_r: f64,
    /// Steady shear plateau (mean over the window) \[kN\].
    pub shear_kn: f64,
    /// Its standard error (block means) \[kN\].
    pub shear_se_kn: f64,
    /// Peak shear during the ramp \[kN\] (not recorded by older files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peak_kn: Option<f64>,
    /// Particle (solid) density ρp the run used \[kg/m³\] (not recorded by older files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub particle_density_kg_m3: Option<f64>,
    /// Bulk density of the stream past the gate, mean of `gate_density_kg_m3` over the
    /// averaging window \[kg/m³\] (not recorded by older files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stream_density_kg_m3: Option<f64>,
    /// Load through the outlet plane, mean over the averaging window \[kN\] (not recorded
    /// by older files). The shear is this load times the shear zone's equivalent friction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outlet_load_kn: Option<f64>,
    /// The outlet servo's target load \[kN\] (`overburden_at = "outlet"` only; not recorded
    /// by older files): shear × target / load is the shear at the target load.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outlet_target_kn: Option<f64>,
    /// Wall time of the run \[s\] (NaN: not recorded).
    pub wall_s: f64,
    /// The fill's identity ([`fill_seed`]): two runs with the same fill seed and fingerprint
    /// are the same fill, not independent samples.
    pub fill_seed: String,
    /// Generator seed of the fill's lattice jitter and radii (`[dem] fill_seed`; absent:
    /// [`DEFAULT_FILL_SEED`], the seed of every run before replicates existed). Written as
    /// 16 hex digits: a TOML integer is signed 64-bit, and most seeds are above 2⁶³.
    #[serde(default, skip_serializing_if = "Option::is_none", with = "hex_seed")]
    pub generator_seed: Option<u64>,
    /// Settings fingerprint ([`Fingerprint`]); absent for runs made before fingerprints.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingerprint: Option<String>,
    /// The invocation that made the run (UTC time and command line).
    pub made_by: String,
    /// Whether the fit written with this file pooled the run.
    #[serde(default)]
    pub pooled: bool,
    /// Why the fit left the run out (empty when pooled).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub skipped_because: String,
    /// A run recorded without a fingerprint and pooled with `--merge-unfingerprinted` gets
    /// the fingerprint of the settings it was pooled with, and here the invocation that
    /// vouched for it (so a later change of the settings skips it like any other run).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub fingerprint_vouched_by: String,
}

/// `Option<u64>` as a string of 16 hex digits (serde `with`).
mod hex_seed {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};

    pub fn serialize<S: Serializer>(v: &Option<u64>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(x) => s.serialize_str(&format!("{x:016x}")),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<u64>, D::Error> {
        let t = String::deserialize(d)?;
        u64::from_str_radix(&t, 16).map(Some).map_err(|e| {
            D::Error::custom(format!(
                "generator_seed \"{t}\": not a 64-bit hex number ({e})"
            ))
        })
    }
}

impl RunRecord {
    /// The run's friction.
    pub fn friction(&self) -> Friction {
        Friction {
            mu_s_coal_coal: self.mu_s_coal_coal,
            mu_s_coal_steel: self.mu_s_coal_steel,
            mu_s_coal_rubber: self.mu_s_coal_rubber,
            mu_r: self.mu_r,
        }
    }

    /// (s, matched force, SE) for the response line ([`Matched::force`]; None when the run
    /// did not record what `m` needs: the start-up peak, or the outlet load and its target).
    pub fn point(&self, m: Matched) -> Option<(f64, f64, f64)> {
        let load = self.outlet_load_kn.zip(self.outlet_target_kn);
        let (f, se) = m.force(self.shear_kn, self.shear_se_kn, self.peak_kn, load)?;
        Some((self.scale, f, se))
    }
}

/// Where the overburden acts, for the log and the calibration note: the outlet servo with
/// the width of its load, or the lid.
pub(super) fn overburden_text(st: &DemSettings) -> String {
    if !st.overburden_at_outlet {
        return "lid (Roberts pv at the lid width)".into();
    }
    let b = st.load_width_m();
    let at = if (b - st.outlet_width_m).abs() < 1e-9 {
        format!("pv(wo)·wo·Lh at wo {b:.3} m")
    } else {
        format!("pv(b)·b·Lh at b {b:.3} m (wo {:.3} m)", st.outlet_width_m)
    };
    format!("outlet ({at} × {}, servoed)", st.overburden_factor)
}

/// The identity of a fill: FNV-1a of the friction rounded to the file's 4 decimals. The
/// model's lattice fill (`FeederDem::lattice_fill`) starts from one fixed generator seed and
/// a fill is a deterministic function of the settings and the friction (bit-identical for
/// any thread count, and cached by its settings), so two runs with the same settings and the
/// same friction are the same fill and the same result, not two samples. Runs at different
/// friction start from the same lattice and part by the settling dynamics. This is the
/// identity from the default generator seed; [`fill_identity`] mixes in another.
pub fn fill_seed(fr: &Friction) -> String {
    fill_identity(fr, DEFAULT_FILL_SEED, None)
}

/// The identity of a fill at friction `fr` from generator seed `generator` (`[dem]
/// fill_seed`): [`fill_seed`] for the default seed (so the runs stored before replicates keep
/// their identity), else the same text with the seed appended. Two fills at the same friction
/// from different generator seeds are independent packings: replicates. `particle_density`
/// is the run's ρp when it varies from run to run within one fingerprint
/// (`--match-stream-density`, whose fingerprint leaves ρp out): appended rounded to
/// 0.1 kg/m³, so two fills at the same friction and different ρp are told apart. `None`
/// (every other run: ρp, if stated, is in the fingerprint) keeps the identity as it was.
pub fn fill_identity(fr: &Friction, generator: u64, particle_density: Option<f64>) -> String {
    let mut text = format!(
        "lattice|{:.4}|{:.4}|{:.4}|{:.4}",
        round4(fr.mu_s_coal_coal),
        round4(fr.mu_s_coal_steel),
        round4(fr.mu_s_coal_rubber),
        round4(fr.mu_r)
    );
    if generator != DEFAULT_FILL_SEED {
        text.push_str(&format!("|g{generator:016x}"));
    }
    if let Some(rho) = particle_density {
        text.push_str(&format!("|p{:.1}", round1(rho)));
    }
    format!("{:016x}", crate::fnv1a(text.as_bytes()))
}

/// Generator seed of replicate `k` (1, 2, …) of a calibration run: the default seed mixed
/// with k by a 64-bit odd constant (splitmix64's multiplier), so replicates are reproducible.
pub fn replicate_seed(k: u64) -> u64 {
    DEFAULT_FILL_SEED ^ k.wrapping_mul(0xbf58_476d_1ce4_e5b9)
}

/// The model settings a calibration run's result depends on besides its friction scale and
/// its fill: every [`DemSettings`] field except the friction itself, its source, VTK output
/// and thread count (results are bit-identical for any thread count), plus the overburden
/// law, the calibration times (fill, ramp, steady, window, blocks), the base friction the
/// scale multiplies, [`FILL_REVISION`] and the crate version. `hash` is FNV-1a over the
/// sorted `field=value` lines.
#[derive(Debug, Clone, PartialEq)]
pub struct Fingerprint {
    /// 16 hex digits.
    pub hash: String,
    /// Field → value (flattened, e.g. `law.kfm`).
    pub fields: BTreeMap<String, String>,
}

pub(super) fn flatten(prefix: &str, v: &serde_json::Value, out: &mut BTreeMap<String, String>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, x, out);
            }
        }
        serde_json::Value::String(s) => {
            out.insert(prefix.to_string(), s.clone());
        }
        other => {
            out.insert(prefix.to_string(), other.to_string());
        }
    }
}

/// Fingerprint of the runs made with `settings` (the per-run settings: fill, ramp and steady
/// times already those of `times`), `law`, `times` and the base friction.
pub fn fingerprint(
    settings: &DemSettings,
    law: Option<&RobertsPressure>,
    times: &CalTimes,
    path: &FrictionPath,
) -> Fingerprint {
    let mut fields = BTreeMap::new();
    if let Ok(v) = serde_json::to_value(settings) {
        flatten("", &v, &mut fields);
    }
    fields.retain(|k, _| {
        !(k.starts_with("friction.")
            || matches!(
                k.as_str(),
                "friction" | "friction_source" | "vtk_interval_s" | "threads" | "fill_seed"
            ))
    });
    // `fine_clumps` (a bool) became `fine_shape`: spheres and the 3-sphere clumps keep the
    // old field and value, so the runs recorded before the other shapes stay pooled
    if let Some(b) = settings.fine_shape.legacy_fine_clumps() {
        fields.remove("fine_shape");
        fields.insert("fine_clumps".into(), b.to_string());
    }
    match law.and_then(|l| serde_json::to_value(l).ok()) {
        Some(v) => flatten("law", &v, &mut fields),
        None => {
            fields.insert("law".into(), "none".into());
        }
    }
    if let Ok(v) = serde_json::to_value(times) {
        flatten("cal", &v, &mut fields);
    }
    if let Ok(v) = serde_json::to_value(path.base) {
        flatten("base", &v, &mut fields);
    }
    // only a path with held coefficients has the field: the plain path's fingerprints stay
    if path.held.iter().any(|&h| h) {
        fields.insert("path.held".into(), path.held_names().join(","));
    }
    fields.insert("fill_revision".into(), FILL_REVISION.to_string());
    fields.insert("crate_version".into(), env!("CARGO_PKG_VERSION").into());
    Fingerprint {
        hash: hash_fields(&fields),
        fields,
    }
}

impl Fingerprint {
    /// The fingerprint of the same settings in `--match-stream-density` mode: without
    /// `particle_density_kg_m3` (each run's ρp is chosen from the stream density, so it
    /// varies by design and goes into the fill identity instead, [`fill_identity`]) and with
    /// `match_stream_density = true`, so that the runs of the two modes never pool.
    pub fn with_stream_matching(mut self) -> Self {
        self.fields.remove("particle_density_kg_m3");
        self.fields.insert(STREAM_MATCH_FIELD.into(), "true".into());
        self.hash = hash_fields(&self.fields);
        self
    }

    /// Whether these are the settings of `--match-stream-density` runs.
    pub fn is_stream_matched(&self) -> bool {
        self.fields
            .get(STREAM_MATCH_FIELD)
            .is_some_and(|v| v == "true")
    }
}

/// The fingerprint field that marks `--match-stream-density` runs.
pub const STREAM_MATCH_FIELD: &str = "match_stream_density";

/// FNV-1a over the sorted `field=value` lines.
pub fn hash_fields(fields: &BTreeMap<String, String>) -> String {
    let text: String = fields.iter().map(|(k, v)| format!("{k}={v}\n")).collect();
    format!("{:016x}", crate::fnv1a(text.as_bytes()))
}

/// The fields in which two settings maps differ, as `field a → b` (at most 6 named).
pub fn settings_diff(old: &BTreeMap<String, String>, new: &BTreeMap<String, String>) -> String {
    let mut d = vec![];
    for k in old
        .keys()
        .chain(new.keys().filter(|k| !old.contains_key(*k)))
    {
        let (a, b) = (old.get(k), new.get(k));
        if a != b {
            d.push(format!(
                "{k} {} → {}",
                a.map_or("(not recorded)", |s| s.as_str()),
                b.map_or("(none)", |s| s.as_str())
            ));
        }
    }
    let n = d.len();
    if n > 6 {
        d.truncate(6);
        d.push(format!("and {} more", n - 6));
    }
    d.join(", ")
}

/// Converts the runs of an older file (`runs = [[μs cc, μs cs, μs cr, μr, shear, SE, wall]]`)
/// to records: s is the projection of the four μ onto the path s × base (least squares,
/// Σ μ·b / Σ b², rounded to 4 decimals), no fingerprint. A row needs at least the first six
/// values (a run without a standard error cannot be weighted).
pub fn legacy_records(rows: &[Vec<f64>], base: &Friction) -> Result<Vec<RunRecord>, String> {
    let b = [
        base.mu_s_coal_coal,
        base.mu_s_coal_steel,
        base.mu_s_coal_rubber,
        base.mu_r,
    ];
    let bb: f64 = b.iter().map(|x| x * x).sum();
    rows.iter()
        .enumerate()
        .map(|(k, r)| {
            if r.len() < 6 {
                return Err(format!(
                    "runs[{k}] has {} values; a run needs [μs cc, μs cs, μs cr, μr, shear kN, SE kN (, wall s)]",
                    r.len()
                ));
            }
            let s: f64 = r[..4].iter().zip(&b).map(|(m, b)| m * b).sum::<f64>() / bb;
            let fr = Friction {
                mu_s_coal_coal: r[0],
                mu_s_coal_steel: r[1],
                mu_s_coal_rubber: r[2],
                mu_r: r[3],
            };
            Ok(RunRecord {
                scale: round4(s),
                mu_s_coal_coal: r[0],
                mu_s_coal_steel: r[1],
                mu_s_coal_rubber: r[2],
                mu_r: r[3],
                shear_kn: r[4],
                shear_se_kn: r[5],
                peak_kn: None,
                particle_density_kg_m3: None,
                stream_density_kg_m3: None,
                outlet_load_kn: None,
                outlet_target_kn: None,
                wall_s: r.get(6).copied().unwrap_or(f64::NAN),
                fill_seed: fill_seed(&fr),
                generator_seed: None,
                fingerprint: None,
                made_by: "an invocation before per-run records (the file's `runs` array)".into(),
                pooled: false,
                skipped_because: String::new(),
                fingerprint_vouched_by: String::new(),
            })
        })
        .collect()
}

/// Largest |μ − s × base| of a run on the friction path \[-\] (the file keeps 4 decimals of
/// μ and of s: 0.5e-4 each, times base ≤ 1).
pub const PATH_TOLERANCE: f64 = 1.0e-4;

/// Runs read from one file, for [`merge_runs`].
#[derive(Debug, Clone)]
pub struct RunSource {
    /// File name, for the messages.
    pub label: String,
    /// Its runs.
    pub records: Vec<RunRecord>,
    /// Its fingerprints (hash → settings).
    pub fingerprints: BTreeMap<String, BTreeMap<String, String>>,
    /// The calibration file that will be rewritten: its skipped runs are written back too
    /// (no run is lost); skipped runs of another `--merge` file stay in that file only.
    pub is_target: bool,
}

/// What [`merge_runs`] decided.
#[derive(Debug, Clone, Default)]
pub struct Merged {
    /// Runs pooled in the fit (pooled = true).
    pub pooled: Vec<RunRecord>,
    /// Runs left out, each with `skipped_because` set, and the file they came from.
    pub skipped: Vec<(String, RunRecord)>,
    /// Every run to write back, in file order (pooled ones and the target file's skipped
    /// ones).
    pub keep: Vec<RunRecord>,
}

/// Decides which earlier runs pool with the new ones: only runs made with the current
/// settings (`current` fingerprint), on the friction `path`, with a finite shear and
/// a positive standard error, and a fill not already pooled. Runs without a fingerprint
/// (older files) pool only when `vouched_by` names the invocation that vouches they were
/// made with the current settings (`--merge-unfingerprinted`); they must still lie on the
/// path, and they take the current fingerprint with `fingerprint_vouched_by` set.
pub fn merge_runs(
    sources: &[RunSource],
    current: &Fingerprint,
    path: &FrictionPath,
    vouched_by: Option<&str>,
    matched: Matched,
) -> Merged {
    let accept_unfingerprinted = vouched_by.is_some();
    let mut m = Merged::default();
    let mut seen: Vec<(String, String, RunRecord)> = vec![]; // (seed, file, record) pooled
    for src in sources {
        for r in &src.records {
            let why = skip_reason(
                r,
                src,
                current,
                path,
                accept_unfingerprinted,
                matched,
                &seen,
            );
            let mut r = r.clone();
            match why {
                None => {
                    r.pooled = true;
                    r.skipped_because.clear();
                    if r.fingerprint.is_none() {
                        r.fingerprint = Some(current.hash.clone());
                        r.fingerprint_vouched_by = vouched_by.unwrap_or_default().to_string();
                    }
                    seen.push((r.fill_seed.clone(), src.label.clone(), r.clone()));
                    m.pooled.push(r.clone());
                    m.keep.push(r);
                }
                Some(w) => {
                    r.pooled = false;
                    r.skipped_because = w;
                    if src.is_target {
                        m.keep.push(r.clone());
                    }
                    m.skipped.push((src.label.clone(), r));
                }
            }
        }
    }
    m
}

pub(super) fn skip_reason(
    r: &RunRecord,
    src: &RunSource,
    current: &Fingerprint,
    path: &FrictionPath,
    accept_unfingerprinted: bool,
    matched: Matched,
    seen: &[(String, String, RunRecord)],
) -> Option<String> {
    match &r.fingerprint {
        Some(h) if *h != current.hash => {
            let diff = src
                .fingerprints
                .get(h)
                .map(|f| settings_diff(f, &current.fields))
                .unwrap_or_else(|| format!("its settings are not listed in {}", src.label));
            return Some(format!(
                "made with other model settings (fingerprint {h}, now {}): {diff}",
                current.hash
            ));
        }
        Some(_) => {}
        None if !accept_unfingerprinted => {
            return Some(
                "no settings fingerprint (made before fingerprints were recorded); \
                 --merge-unfingerprinted pools it if it was made with the current settings"
                    .into(),
            );
        }
        None => {}
    }
    let fr = r.friction();
    let off = path.offset(&fr, r.scale);
    if off.is_nan() || off > PATH_TOLERANCE {
        return Some(format!(
            "not on the friction path {} at s = {} (μ off by up to {off:.2e})",
            path.text(),
            r.scale
        ));
    }
    if !(r.shear_kn.is_finite() && r.shear_se_kn.is_finite() && r.shear_se_kn > 0.0) {
        return Some(format!(
            "no valid shear (shear {} ± {} kN)",
            r.shear_kn, r.shear_se_kn
        ));
    }
    if r.point(matched).is_none() {
        return Some(match matched {
            Matched::Peak => "no start-up peak recorded (--match peak matches the peak)".into(),
            _ => "no outlet load and target load recorded (--match target-load needs both; \
                  runs made before loads were recorded per run did not record them)"
                .into(),
        });
    }
    let matched = current.is_stream_matched();
    if matched && (r.particle_density_kg_m3.is_none() || r.stream_density_kg_m3.is_none()) {
        return Some(
            "no particle density or stream density recorded (--match-stream-density needs both)"
                .into(),
        );
    }
    let own = fill_identity(
        &fr,
        r.generator_seed.unwrap_or(DEFAULT_FILL_SEED),
        r.particle_density_kg_m3.filter(|_| matched),
    );
    if r.fill_seed != own {
        return Some(format!(
            "fill seed {} does not belong to its friction and generator seed ({own})",
            r.fill_seed
        ));
    }
    if let Some((_, file, first)) = seen.iter().find(|(s, _, _)| *s == r.fill_seed) {
        return Some(
            if first.shear_kn == r.shear_kn && first.shear_se_kn == r.shear_se_kn {
                format!(
                    "the same run as one already pooled from {file} (fill seed {})",
                    r.fill_seed
                )
            } else {
                format!(
                    "fill seed {} already used by a run pooled from {file} (s {}, {:.2} kN): the same fill twice is not an independent sample",
                    r.fill_seed, first.scale, first.shear_kn
                )
            },
        );
    }
    None
}

/// Reads a calibration file's runs (older `runs` arrays converted with `base`).
pub fn read_runs(
    path: &Path,
    base: &Friction,
    is_target: bool,
) -> Result<RunSource, FeederDemError> {
    let bad = |m: String| FeederDemError::Calibration {
        file: path.display().to_string(),
        message: m,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let c: CalibrationFile = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let mut records = legacy_records(&c.runs, base).map_err(bad)?;
    records.extend(c.run);
    Ok(RunSource {
        label: path.display().to_string(),
        records,
        fingerprints: c.fingerprints,
        is_target,
    })
}

/// Reads the friction values of a calibration file.
pub fn read_calibration(path: &Path) -> Result<Friction, FeederDemError> {
    read_calibration_values(path).map(|v| v.0)
}

/// Reads the friction values of a calibration file and its particle density ρp when it has
/// one (written by `feeder calibrate --match-stream-density`; older files: None).
pub fn read_calibration_values(path: &Path) -> Result<(Friction, Option<f64>), FeederDemError> {
    let bad = |m: String| FeederDemError::Calibration {
        file: path.display().to_string(),
        message: m,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let c: CalibrationFile = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    for (k, v) in [
        ("mu_s_coal_coal", c.mu_s_coal_coal),
        ("mu_s_coal_steel", c.mu_s_coal_steel),
        ("mu_s_coal_rubber", c.mu_s_coal_rubber),
        ("mu_r", c.mu_r),
    ] {
        if !(v.is_finite() && (0.0..=5.0).contains(&v)) {
            return Err(bad(format!("{k} = {v} must be in [0, 5]")));
        }
    }
    let (lo, hi) = MATCHED_DENSITY_RANGE_KG_M3;
    if let Some(r) = c.particle_density_kg_m3
        && !(r.is_finite() && (lo..=hi).contains(&r))
    {
        return Err(bad(format!(
            "particle_density_kg_m3 = {r} must be in [{lo}, {hi}] kg/m³"
        )));
    }
    Ok((
        Friction {
            mu_s_coal_coal: c.mu_s_coal_coal,
            mu_s_coal_steel: c.mu_s_coal_steel,
            mu_s_coal_rubber: c.mu_s_coal_rubber,
            mu_r: c.mu_r,
        },
        c.particle_density_kg_m3,
    ))
}
