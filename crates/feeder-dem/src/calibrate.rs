//! Calibration of the friction coefficients to the site shear force (`feeder calibrate`)
//! and the calibration file `models/dem_calibration.toml`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::config::{DEFAULT_FILL_SEED, FRICTION_KEYS, held_flags};
use super::{FeederDemError, Friction};
pub use feeder_model::dem_table::Matched;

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
fn overburden_text(st: &DemSettings) -> String {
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
    format!("{:016x}", super::fnv1a(text.as_bytes()))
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

fn flatten(prefix: &str, v: &serde_json::Value, out: &mut BTreeMap<String, String>) {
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
    format!("{:016x}", super::fnv1a(text.as_bytes()))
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

fn skip_reason(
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

use std::path::PathBuf;
use std::time::Instant;

use super::cli::print_summary;
use super::output::Row;
use super::run::{self, FILL_REVISION, RunOptions, RunSummary, prepare, run_belt};
use super::{DemSettings, FeederDem, RobertsPressure, io_err, overburden_law};
use feeder_model::scenario::Scenario;

/// Site horizontal shear force, CV014 after alteration (reference-data §4) \[kN\].
pub const TARGET_SHEAR_KN: f64 = 90.89;
/// Calibration tolerance (reference-data §4: ± 2 %).
pub const TARGET_TOLERANCE: f64 = 0.02;
/// Bounds of the scale factor on the base friction vector.
pub const SCALE_BOUNDS: (f64, f64) = (0.3, 3.0);

/// Simulated times of one calibration run: a fresh fill and settle AT THE CANDIDATE'S OWN
/// FRICTION (the packing and the arching in the hopper depend on it; switching μ after a
/// fill made at another friction measures that other fill), a 1 s belt ramp and 3 s of
/// steady running, the shear averaged over the last 2.5 s.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CalTimes {
    /// Fill and settle \[s\].
    pub fill_s: f64,
    /// Belt ramp \[s\].
    pub ramp_s: f64,
    /// Steady running \[s\].
    pub steady_s: f64,
    /// Averaging window at the end of the steady running \[s\].
    pub window_s: f64,
    /// Blocks of the window for the standard error of the mean.
    pub blocks: usize,
}

/// Default calibration times. The 8 s fill (the scenario runs use 10 s) is checked by every
/// run's settle diagnostics (belt load change over the last second, lid drift, kinetic
/// energy, outlet load / Vf): the lids reach their pressure by ≈ 3.5 s and the outlet
/// servo converges within ≈ 3 s after that.
pub const CAL_TIMES: CalTimes = CalTimes {
    fill_s: 8.0,
    ramp_s: 1.0,
    steady_s: 3.0,
    window_s: 2.5,
    blocks: 10,
};

/// Settle state at the end of a fill (means over the last second vs the second before).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct Settle {
    /// Relative change of the mean belt load between the two last seconds.
    pub belt_load_change: f64,
    /// Largest lid segment movement over the last second \[m\].
    pub lid_drift_m: f64,
    /// Mean lid pressure / target over the last second.
    pub lid_ratio: f64,
    /// Kinetic energy per particle mass at the end, as a speed √(2 E/m) \[m/s\].
    pub rms_speed_m_s: f64,
    /// Overburden gain at the end of the fill.
    pub lid_gain: f64,
    /// Force through the outlet plane at the end of the fill / Vf target (1 when the outlet
    /// servo is on and converged).
    pub outlet_ratio: f64,
    /// Largest contact overlap δn/R at the end of the fill (soft coal, G = 1 MPa).
    pub max_overlap_ratio: f64,
}

/// One calibration run.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CalRun {
    /// What the run was for ("search" or "sensitivity <μ>").
    pub purpose: &'static str,
    /// Scale on the base friction (search runs; NaN for sensitivity runs).
    pub scale: f64,
    /// Friction of the run.
    pub friction: Friction,
    /// Plateau shear force on the belt (mean over the window) \[kN\].
    pub shear_kn: f64,
    /// Standard error of that mean (block means) \[kN\].
    pub shear_se_kn: f64,
    /// Peak shear during the ramp \[kN\].
    pub peak_kn: f64,
    /// Vertical load on the belt \[kN\].
    pub belt_load_kn: f64,
    /// Vertical force through the outlet plane (belt load − weight below the outlet −
    /// weight downstream) \[kN\].
    pub outlet_load_kn: f64,
    /// The outlet servo's target load \[kN\] (NaN without the outlet servo).
    pub outlet_target_kn: f64,
    /// Fx on the skirts, hopper liners, gate \[kN\].
    pub fx_walls_kn: [f64; 3],
    /// Mass flow through the gate \[t/h\].
    pub gate_flow_tph: f64,
    /// Particle (solid) density ρp of the run \[kg/m³\].
    pub particle_density_kg_m3: f64,
    /// Bulk density of the stream past the gate, mean of `gate_density_kg_m3` over the
    /// window \[kg/m³\].
    pub stream_density_kg_m3: f64,
    /// Settle diagnostics of the fill.
    pub settle: Settle,
    /// Whether the fill came from the checkpoint.
    pub fill_cached: bool,
    /// Wall time (fill + belt) \[s\].
    pub wall_s: f64,
    /// Generator seed of the fill (`[dem] fill_seed`).
    pub generator_seed: u64,
    /// Whether ρp was chosen by `--match-stream-density` (then it is part of the fill's
    /// identity, [`fill_identity`]).
    pub stream_matched: bool,
}

impl CalRun {
    /// The force matched to the site value and its SE \[kN\] ([`Matched::force`]; NaN when
    /// the run lacks what `m` needs).
    pub fn matched(&self, m: Matched) -> (f64, f64) {
        let load = Some((self.outlet_load_kn, self.outlet_target_kn));
        m.force(self.shear_kn, self.shear_se_kn, Some(self.peak_kn), load)
            .unwrap_or((f64::NAN, f64::NAN))
    }

    /// The matched force alone \[kN\] ([`CalRun::matched`]).
    pub fn matched_kn(&self, m: Matched) -> f64 {
        self.matched(m).0
    }
}

/// Friction scaled along the search path: μ = s × base (all four coefficients together).
pub fn scaled(base: &Friction, s: f64) -> Friction {
    FrictionPath::from(*base).at(s)
}

/// The search path of the calibration: μ = s × base for every coefficient except the held
/// ones (`[dem] calibration_held`), which keep their base value at every s — e.g. the
/// coal–steel μs set from the lab's wall friction while the rest is fitted to the site shear.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct FrictionPath {
    /// The scenario's own `[dem]` friction (not an earlier calibration's).
    pub base: Friction,
    /// Which coefficients are held at their base value, in the order of [`FRICTION_KEYS`].
    pub held: [bool; 4],
}

impl From<Friction> for FrictionPath {
    /// The plain path: every coefficient scaled.
    fn from(base: Friction) -> Self {
        Self {
            base,
            held: [false; 4],
        }
    }
}

fn friction_values(f: &Friction) -> [f64; 4] {
    [
        f.mu_s_coal_coal,
        f.mu_s_coal_steel,
        f.mu_s_coal_rubber,
        f.mu_r,
    ]
}

impl FrictionPath {
    /// The path of `base` with the coefficients named in `held` (`[dem] calibration_held`)
    /// held; an unknown name, a repeated one, or all four held is an error naming the key.
    pub fn new(base: Friction, held: &[String]) -> Result<Self, FeederDemError> {
        let held = held_flags(held).map_err(|why| {
            FeederDemError::Invalid(format!("[dem] calibration_held = {held:?}: {why}"))
        })?;
        Ok(Self { base, held })
    }

    /// The friction at scale s.
    pub fn at(&self, s: f64) -> Friction {
        let b = friction_values(&self.base);
        let v: [f64; 4] = std::array::from_fn(|k| if self.held[k] { b[k] } else { b[k] * s });
        Friction {
            mu_s_coal_coal: v[0],
            mu_s_coal_steel: v[1],
            mu_s_coal_rubber: v[2],
            mu_r: v[3],
        }
    }

    /// The largest |μ − path(s)| of `fr` (NaN if any is NaN).
    pub fn offset(&self, fr: &Friction, s: f64) -> f64 {
        let p = friction_values(&self.at(s));
        friction_values(fr)
            .iter()
            .zip(p)
            .map(|(m, q)| (m - q).abs())
            .fold(
                0.0,
                |a: f64, d| if d.is_nan() { f64::NAN } else { a.max(d) },
            )
    }

    /// The scale of a friction on this path, read off its first scaled coefficient.
    pub fn scale_of(&self, fr: &Friction) -> f64 {
        let k = self.held.iter().position(|h| !h).unwrap_or(0);
        friction_values(fr)[k] / friction_values(&self.base)[k]
    }

    /// The names of the held coefficients.
    pub fn held_names(&self) -> Vec<&'static str> {
        FRICTION_KEYS
            .iter()
            .zip(self.held)
            .filter_map(|(k, h)| h.then_some(*k))
            .collect()
    }

    /// "μ = s × base (base μs cc …)" and the held values, for logs and the file's note.
    pub fn text(&self) -> String {
        let b = &self.base;
        let mut t = format!(
            "μ = s × base (base μs cc {:.3}, cs {:.3}, cr {:.3}, μr {:.3})",
            b.mu_s_coal_coal, b.mu_s_coal_steel, b.mu_s_coal_rubber, b.mu_r
        );
        if self.held.iter().any(|&h| h) {
            let v = friction_values(b);
            let held: Vec<String> = FRICTION_KEYS
                .iter()
                .zip(self.held)
                .zip(v)
                .filter(|((_, h), _)| *h)
                .map(|((k, _), x)| format!("{k} {x:.4}"))
                .collect();
            t.push_str(&format!(
                " except {} held at the base value (`[dem] calibration_held`)",
                held.join(", ")
            ));
        }
        t
    }
}

/// Mean and standard error of `x` from `blocks` consecutive block means.
pub fn block_mean_se(x: &[f64], blocks: usize) -> (f64, f64) {
    let n = x.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let b = blocks.clamp(2, n.max(2));
    let len = n / b;
    if len == 0 {
        return (mean, f64::NAN);
    }
    let means: Vec<f64> = (0..b)
        .map(|k| x[k * len..(k + 1) * len].iter().sum::<f64>() / len as f64)
        .collect();
    let mb = means.iter().sum::<f64>() / b as f64;
    let var = means.iter().map(|m| (m - mb).powi(2)).sum::<f64>() / (b - 1) as f64;
    (mean, (var / b as f64).sqrt())
}

fn settle_of(m: &FeederDem, rows: &[Row], t_fill: f64) -> Settle {
    let win = |a: f64, b: f64| -> Vec<&Row> {
        rows.iter()
            .filter(|r| r.s.t_s > a && r.s.t_s <= b)
            .collect()
    };
    let last = win(t_fill - 1.0, t_fill + 1e-9);
    let prev = win(t_fill - 2.0, t_fill - 1.0);
    let mean = |v: &[&Row], f: &dyn Fn(&Row) -> f64| {
        v.iter().map(|r| f(r)).sum::<f64>() / v.len().max(1) as f64
    };
    let fz1 = mean(&last, &|r| r.s.fz_belt_n);
    let fz0 = mean(&prev, &|r| r.s.fz_belt_n);
    let zmin: Vec<f64> = last.iter().map(|r| r.s.lid_min_z_m).collect();
    let drift = zmin.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - zmin.iter().copied().fold(f64::INFINITY, f64::min);
    let e = m.world.energy();
    let mass = m.world.total_mass_kg().max(1e-9);
    Settle {
        belt_load_change: if fz0.abs() > 0.0 {
            (fz1 - fz0) / fz0
        } else {
            f64::NAN
        },
        lid_drift_m: if drift.is_finite() { drift } else { f64::NAN },
        lid_ratio: mean(&last, &|r| {
            r.s.lid_pressure_pa / r.s.lid_target_pa.max(1e-9)
        }),
        rms_speed_m_s: (2.0 * e.kinetic_translational_j / mass).sqrt(),
        lid_gain: m.lid_gain(),
        outlet_ratio: m
            .outlet_target_n()
            .map(|t| mean(&last, &|r| r.s.outlet_load_n) / t)
            .unwrap_or(f64::NAN),
        max_overlap_ratio: m.world.contact_stats().max_overlap_ratio,
    }
}

/// One calibration run: fill and settle at the friction `fr` (checkpoint cached in
/// `out_dir`, keyed by the settings including the friction), ramp, steady running.
pub fn calibration_run(
    settings: &DemSettings,
    law: Option<RobertsPressure>,
    fr: &Friction,
    times: &CalTimes,
    out_dir: &Path,
    purpose: &'static str,
    scale: f64,
) -> Result<CalRun, FeederDemError> {
    let t0 = Instant::now();
    let st = run_settings(settings, fr, times);
    let (mut m, cached, mut rows, _) = prepare(&st, law, out_dir, true, None)?;
    let key = super::run::fill_key(&st, law.as_ref());
    let side = out_dir.join(format!("fill-{key:016x}.settle.json"));
    let settle = if cached {
        std::fs::read(&side)
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok())
            .unwrap_or_default()
    } else {
        let s = settle_of(&m, &rows, st.fill_time_s);
        let _ = std::fs::write(&side, serde_json::to_vec_pretty(&s).unwrap_or_default());
        s
    };
    let t_end = st.fill_time_s + st.ramp_time_s + st.steady_time_s;
    let mut files = vec![];
    run_belt(&mut m, t_end, &mut rows, None, None, &mut files)?;
    let csv = out_dir.join(format!("run-{key:016x}.csv"));
    super::output::write_csv(&csv, &rows)?;
    let wa = t_end - times.window_s;
    let sel: Vec<&Row> = rows.iter().filter(|r| r.s.t_s > wa).collect();
    let shear: Vec<f64> = sel.iter().map(|r| r.s.shear_belt_n / 1e3).collect();
    let (mean, se) = block_mean_se(&shear, times.blocks);
    let avg =
        |f: &dyn Fn(&Row) -> f64| sel.iter().map(|r| f(r)).sum::<f64>() / sel.len().max(1) as f64;
    let peak = rows
        .iter()
        .filter(|r| r.s.t_s > st.fill_time_s && r.s.t_s <= st.fill_time_s + st.ramp_time_s + 0.5)
        .map(|r| r.s.shear_belt_n / 1e3)
        .fold(0.0, f64::max);
    Ok(CalRun {
        purpose,
        scale,
        friction: *fr,
        shear_kn: mean,
        shear_se_kn: se,
        peak_kn: peak,
        belt_load_kn: avg(&|r| r.s.fz_belt_n / 1e3),
        outlet_load_kn: avg(&|r| r.s.outlet_load_n / 1e3),
        outlet_target_kn: m
            .outlet_target_n()
            .filter(|_| st.overburden_at_outlet)
            .map_or(f64::NAN, |t| t / 1e3),
        fx_walls_kn: [
            avg(&|r| r.s.fx_skirts_n / 1e3),
            avg(&|r| r.s.fx_hopper_n / 1e3),
            avg(&|r| r.s.fx_gate_n / 1e3),
        ],
        gate_flow_tph: avg(&|r| r.gate_flow_tph),
        particle_density_kg_m3: st.coal_density_kg_m3(),
        stream_density_kg_m3: avg(&|r| r.gate_density_kg_m3),
        settle,
        fill_cached: cached,
        wall_s: t0.elapsed().as_secs_f64(),
        generator_seed: st.fill_seed,
        stream_matched: false,
    })
}

/// Result of `feeder calibrate`.
#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    /// Which simulated force was matched to the site value.
    pub target: &'static str,
    /// The search path: the base friction (the scenario's `[dem]` values) and the held
    /// coefficients.
    pub path: FrictionPath,
    /// Fitted scale on the base vector: s* of the pooled response line when it crosses the
    /// target inside [`SCALE_BOUNDS`] with a positive slope, else the run nearest the target.
    pub scale: f64,
    /// Standard error of s* (NaN without a response line).
    pub scale_se: f64,
    /// Fitted friction.
    pub friction: Friction,
    /// Matched force at the fitted friction \[kN\]: the line's F(s*) (the target), or the
    /// nearest run's.
    pub shear_kn: f64,
    /// Its standard error \[kN\] (the line's at s*, or the run's).
    pub shear_se_kn: f64,
    /// Whether the fitted force is within ± 2 % of 90.89 kN: the line's SE at s* (pooled)
    /// or the nearest run's |F − 90.89| (no line); with `--match-stream-density` also the
    /// stream density of the run nearest s* within ± 2 % of the site's
    /// ([`StreamMatch::within_tolerance`]).
    pub within_tolerance: bool,
    /// Why the search stopped.
    pub stop: String,
    /// Run times.
    pub times: CalTimes,
    /// The new runs of this invocation, in order.
    pub runs: Vec<CalRun>,
    /// Earlier runs pooled with them.
    pub prior: Vec<RunRecord>,
    /// dF/ds along the path at the fitted point (secant of the two nearest runs) \[kN per
    /// unit s\].
    pub slope_kn_per_scale: f64,
    /// Weighted straight line through the pooled runs near the target (None with < 2
    /// distinct s).
    pub response: Option<ResponseLine>,
    /// `--match-stream-density`: the fitted particle density ρp = ρ_site / φ̂(s*) \[kg/m³\]
    /// (None in the default mode, or without a run with a stream density).
    pub particle_density_kg_m3: Option<f64>,
    /// `--match-stream-density`: how the stream density was matched.
    pub stream_match: Option<StreamMatch>,
}

/// The stream-density match of a `--match-stream-density` calibration.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StreamMatch {
    /// The site's bulk density of the stream past the gate \[kg/m³\].
    pub target_kg_m3: f64,
    /// Packing fraction φ̂(s*) of the stream ([`phi_hat`]).
    pub packing_fraction: f64,
    /// Runs behind φ̂.
    pub runs: usize,
    /// (s, stream density \[kg/m³\]) of the pooled run nearest s* that recorded one.
    pub nearest_run: Option<(f64, f64)>,
    /// Whether that run's stream density is within ± 2 % of the target.
    pub within_tolerance: bool,
}

/// The model set-up of a calibration: settings, overburden law, base friction, run times
/// and their fingerprint.
#[derive(Debug, Clone)]
pub struct CalSetup {
    /// The scenario's DEM settings.
    pub settings: DemSettings,
    /// Overburden law.
    pub law: Option<RobertsPressure>,
    /// The search path: the base friction (the scenario's own `[dem]` values, not an earlier
    /// calibration's) and the coefficients `[dem] calibration_held` holds at it.
    pub path: FrictionPath,
    /// Run times.
    pub times: CalTimes,
    /// Fingerprint of the runs this set-up makes.
    pub fingerprint: Fingerprint,
    /// The calibration file: the one the scenario reads (`[dem] calibration_file`), else
    /// `dem_calibration.toml` next to it.
    pub file: PathBuf,
    /// The site's bulk density of the stream past the gate (`outlet.bulk_density_kg_m3`,
    /// seed 9.1/9.4: 860) \[kg/m³\].
    pub site_density_kg_m3: f64,
    /// `--match-stream-density`: each run's ρp is chosen so that the stream past the gate
    /// has the site's bulk density ([`stream_matched_density`]); the fingerprint is
    /// [`Fingerprint::with_stream_matching`].
    pub match_stream_density: bool,
}

impl CalSetup {
    /// The set-up of `scenario` with the default [`CAL_TIMES`] (the default mode: ρp the
    /// scenario's).
    pub fn new(scenario: &Scenario) -> Result<Self, FeederDemError> {
        Self::with_mode(scenario, false)
    }

    /// The set-up of `scenario`, with `match_stream_density` the mode of
    /// `--match-stream-density`.
    pub fn with_mode(
        scenario: &Scenario,
        match_stream_density: bool,
    ) -> Result<Self, FeederDemError> {
        let mut settings = DemSettings::from_scenario(scenario)?;
        let mut plain = scenario.clone();
        if let Some(d) = plain.dem.as_mut() {
            d.calibration_file = Some(String::new());
        }
        let own = DemSettings::from_scenario(&plain)?;
        let held = scenario
            .dem
            .as_ref()
            .and_then(|d| d.calibration_held.clone())
            .unwrap_or_default();
        let path = FrictionPath::new(own.friction, &held)?;
        // ρp is the scenario's own, not one an earlier calibration wrote into the calibration
        // file (the runs of the default mode keep their fingerprint)
        settings.particle_density_kg_m3 = own.particle_density_kg_m3;
        let law = overburden_law(scenario, &settings)?.map(|l| l.0);
        let times = CAL_TIMES;
        let mut fingerprint = fingerprint(
            &run_settings(&settings, &Friction::default(), &times),
            law.as_ref(),
            &times,
            &path,
        );
        if match_stream_density {
            fingerprint = fingerprint.with_stream_matching();
        }
        Ok(Self {
            settings,
            law,
            path,
            times,
            fingerprint,
            // the file the scenario reads its friction from (`[dem] calibration_file`); a
            // scenario that names none ("") still calibrates into the default name beside it
            file: super::calibration_path(scenario)
                .unwrap_or_else(|| super::scenario_relative(scenario, super::CALIBRATION_FILE)),
            site_density_kg_m3: scenario.outlet.bulk_density_kg_m3,
            match_stream_density,
        })
    }
}

/// The settings of one calibration run: `settings` at the friction `fr` with the
/// calibration times.
pub fn run_settings(settings: &DemSettings, fr: &Friction, times: &CalTimes) -> DemSettings {
    let mut st = settings.clone();
    st.friction = *fr;
    st.fill_time_s = times.fill_s;
    st.ramp_time_s = times.ramp_s;
    st.steady_time_s = times.steady_s;
    st
}

/// Options of the search.
#[derive(Debug, Clone, Copy, Default)]
pub struct SearchOptions {
    /// Most new runs (0: none, re-fit the pooled earlier runs).
    pub max_runs: usize,
    /// The force matched to the site shear.
    pub matched: Matched,
    /// Scale of the first new run (None: s* of the pooled earlier runs, else 1).
    pub start_scale: Option<f64>,
    /// Replicate runs at the fitted s* after the search, each from its own fill generator
    /// seed ([`replicate_seed`]): the fill-to-fill scatter, pooled like every run.
    pub replicates: usize,
}

/// The response line of `pts` when it calibrates: a positive slope (more friction, more
/// shear) and s* inside [`SCALE_BOUNDS`].
pub fn adopted_line(pts: &[(f64, f64, f64)], target: f64) -> Option<ResponseLine> {
    let (lo, hi) = SCALE_BOUNDS;
    response_line(pts, target)
        .filter(|l| l.slope_kn > 0.0 && l.s_star.is_finite() && (lo..=hi).contains(&l.s_star))
}

/// Step of the nearly-noiseless search of a first calibration: s from the ratio
/// target/F after one run, then regula falsi inside a bracket or a secant step outside it.
/// Err: why the search stops.
fn search_step(pts: &[(f64, f64, f64)]) -> Result<f64, String> {
    let (lo, hi) = SCALE_BOUNDS;
    let by_distance = |a: &(f64, f64, f64), b: &(f64, f64, f64)| {
        (a.1 - TARGET_SHEAR_KN)
            .abs()
            .total_cmp(&(b.1 - TARGET_SHEAR_KN).abs())
    };
    let best = pts.iter().copied().min_by(by_distance).ok_or("no runs")?;
    // bracket: nearest points below and above the target
    let below = pts
        .iter()
        .copied()
        .filter(|p| p.1 < TARGET_SHEAR_KN)
        .max_by(|a, b| a.1.total_cmp(&b.1));
    let above = pts
        .iter()
        .copied()
        .filter(|p| p.1 > TARGET_SHEAR_KN)
        .min_by(|a, b| a.1.total_cmp(&b.1));
    let next = match (below, above) {
        (Some(a), Some(b)) => a.0 + (TARGET_SHEAR_KN - a.1) * (b.0 - a.0) / (b.1 - a.1),
        _ if pts.len() == 1 => (best.0 * TARGET_SHEAR_KN / best.1.max(1.0)).clamp(lo, hi),
        _ => {
            // secant through the two points nearest the target
            let mut q = pts.to_vec();
            q.sort_by(by_distance);
            let (a, b) = (q[0], q[1]);
            let slope = (b.1 - a.1) / (b.0 - a.0);
            if !(slope.is_finite()) || (b.1 - a.1).abs() < 2.0 * (a.2.hypot(b.2)) {
                // response flat within the noise: try the far bound once
                let far = if TARGET_SHEAR_KN > a.1 { hi } else { lo };
                if pts.iter().any(|p| (p.0 - far).abs() < 1e-6) {
                    return Err(format!(
                        "shear does not respond to μ beyond its noise (ΔF {:.2} kN between s {:.3} and {:.3}, SE {:.2}); bound s = {far} already run",
                        b.1 - a.1,
                        a.0,
                        b.0,
                        a.2.hypot(b.2)
                    ));
                }
                far
            } else {
                (a.0 + (TARGET_SHEAR_KN - a.1) / slope).clamp(lo, hi)
            }
        }
    };
    if pts.iter().any(|p| (p.0 - next).abs() < 1e-3) {
        return Err(format!(
            "the search returns to s = {next:.3}, already run: the target is not reachable in s ∈ [{lo}, {hi}]"
        ));
    }
    Ok(next)
}

/// Scale of the first new run: `start_scale` (--start-scale), else s* of the earlier runs
/// `pts`, else a search step from them, else s = 1.
pub fn first_scale(start_scale: Option<f64>, pts: &[(f64, f64, f64)]) -> f64 {
    start_scale.unwrap_or_else(|| {
        adopted_line(pts, TARGET_SHEAR_KN)
            .map(|l| l.s_star)
            .or_else(|| search_step(pts).ok())
            .unwrap_or(1.0)
    })
}

/// Smallest span of s over which [`phi_hat`] fits a line rather than taking the mean. φ falls
/// by ≈ 0.028 per unit s (727 → 666 kg/m³ at ρp 1357 over s 1 → 2.6) and scatters by ≈ 1 %
/// (≈ 0.005) from run to run, so over a span of 0.05 the fitted slope would be noise five
/// times the signal and extrapolate wildly; over 0.3 the change (≈ 0.008) is above it.
pub const PHI_LINE_MIN_SPAN: f64 = 0.3;

/// Packing fraction φ = ρ_stream / ρp of the stream past the gate at scale `s`, estimated
/// from the runs' (s, φ) `pts`: the least-squares straight line φ(s) through them when their
/// s span at least [`PHI_LINE_MIN_SPAN`] (φ falls with the friction: more friction, looser
/// stream; it barely depends on ρp), else the mean φ (one run, replicates, or runs close
/// together in s), None without runs.
pub fn phi_hat(pts: &[(f64, f64)], s: f64) -> Option<f64> {
    if pts.is_empty() {
        return None;
    }
    let n = pts.len() as f64;
    let sbar = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let pbar = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - sbar).powi(2)).sum();
    let span = pts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max)
        - pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    if span < PHI_LINE_MIN_SPAN || sxx <= 1e-12 {
        return Some(pbar);
    }
    let b = pts.iter().map(|p| (p.0 - sbar) * (p.1 - pbar)).sum::<f64>() / sxx;
    Some(pbar + b * (s - sbar))
}

/// Range of ρp `--match-stream-density` accepts \[kg/m³\]: coal is 1300–1500 (seed Table
/// 12); a packing fraction of 0.17–1.7 at 860 kg/m³ is no sphere packing.
pub const MATCHED_DENSITY_RANGE_KG_M3: (f64, f64) = (500.0, 5000.0);

/// The ρp of a `--match-stream-density` run: ρ_site / φ̂ (rounded to 0.1 kg/m³), or the
/// scenario's own ρp `own` when no run has a stream density yet (`phi` None). Err for a
/// ρp outside [`MATCHED_DENSITY_RANGE_KG_M3`] or not finite.
pub fn stream_matched_density(
    site_kg_m3: f64,
    phi: Option<f64>,
    own_kg_m3: f64,
) -> Result<f64, FeederDemError> {
    let rho = round1(phi.map_or(own_kg_m3, |p| site_kg_m3 / p));
    let (lo, hi) = MATCHED_DENSITY_RANGE_KG_M3;
    if !(rho.is_finite() && (lo..=hi).contains(&rho)) {
        return Err(FeederDemError::Invalid(format!(
            "--match-stream-density: particle density ρp = {rho} kg/m³ ({}) is outside [{lo}, {hi}] kg/m³; the stream densities of the runs do not give a usable packing fraction",
            match phi {
                Some(p) => format!("site stream {site_kg_m3} kg/m³ / φ̂(s) {p:.4}"),
                None => "the scenario's own".into(),
            }
        )));
    }
    Ok(rho)
}

/// (s, φ) of a run for [`phi_hat`]: both densities recorded, finite and positive.
fn phi_point(s: f64, rho_p: Option<f64>, stream: Option<f64>) -> Option<(f64, f64)> {
    let (r, q) = (rho_p?, stream?);
    (s.is_finite() && r.is_finite() && q.is_finite() && r > 0.0 && q > 0.0).then(|| (s, q / r))
}

/// The (s, φ) points of records.
pub fn phi_points(records: &[RunRecord]) -> Vec<(f64, f64)> {
    records
        .iter()
        .filter_map(|r| phi_point(r.scale, r.particle_density_kg_m3, r.stream_density_kg_m3))
        .collect()
}

/// A new run of `setup`'s mode: marks it stream-matched with `--match-stream-density`, and then
/// adds its (s, φ) to `phi_pts` for the next run's ρp.
fn mark_stream_matched(setup: &CalSetup, r: &mut CalRun, phi_pts: &mut Vec<(f64, f64)>) {
    r.stream_matched = setup.match_stream_density;
    if !setup.match_stream_density {
        return;
    }
    if let Some(p) = phi_point(
        r.scale,
        Some(r.particle_density_kg_m3),
        Some(r.stream_density_kg_m3),
    ) {
        phi_pts.push(p);
    }
}

/// The settings and ρp of a new run at scale `s`: in `--match-stream-density` mode the set-up's
/// settings at ρp = ρ_site / φ̂(s) from `phi_pts` (logged), else the set-up's settings as
/// they are (ρp None: not part of the fill identity).
fn density_for_run(
    setup: &CalSetup,
    s: f64,
    phi_pts: &[(f64, f64)],
    log: &mut dyn std::io::Write,
) -> Result<(DemSettings, Option<f64>), FeederDemError> {
    let mut st = setup.settings.clone();
    let Some(rho) = run_density(setup, s, phi_pts)? else {
        return Ok((st, None));
    };
    let _ = match phi_hat(phi_pts, s) {
        Some(p) => writeln!(
            log,
            "ρp = {rho:.1} kg/m³ (φ̂(s = {s:.4}) = {p:.4} from {} runs; site stream {:.0} kg/m³ / φ̂)",
            phi_pts.len(),
            setup.site_density_kg_m3
        ),
        None => writeln!(
            log,
            "ρp = {rho:.1} kg/m³ (the scenario's own: no run with a stream density yet)"
        ),
    };
    st.particle_density_kg_m3 = Some(rho);
    Ok((st, Some(rho)))
}

/// The ρp a `--match-stream-density` run at `s` would get, for its fill identity (None in the
/// default mode or when the ρp is refused; the run itself then reports why).
fn identity_density(setup: &CalSetup, s: f64, phi_pts: &[(f64, f64)]) -> Option<f64> {
    run_density(setup, s, phi_pts).ok().flatten()
}

/// The ρp of a run of `setup` at `s`: None in the default mode, else
/// [`stream_matched_density`] at φ̂(s).
fn run_density(
    setup: &CalSetup,
    s: f64,
    phi_pts: &[(f64, f64)],
) -> Result<Option<f64>, FeederDemError> {
    if !setup.match_stream_density {
        return Ok(None);
    }
    stream_matched_density(
        setup.site_density_kg_m3,
        phi_hat(phi_pts, s),
        setup.settings.coal_density_kg_m3(),
    )
    .map(Some)
}

/// Step between candidate scales when a candidate's fill is already in the file.
pub const SEED_NUDGE: f64 = 0.005;

/// The scale nearest `s` (s, s + δ, s − δ, s + 2δ, … with δ = [`SEED_NUDGE`], inside
/// [`SCALE_BOUNDS`]) whose fill seed is not in `used`: a new run must be a new fill. The
/// nudge of 0.2 % in μ moves the shear by ≈ 0.2 kN (dF/ds ≈ 36 kN), far below the ≈ 4 kN
/// scatter between fills. None when 21 candidates are all used. `particle_density(c)`: the
/// ρp of a run at scale c for its identity ([`fill_identity`]; `None` except with
/// `--match-stream-density`).
pub fn unused_scale(
    s: f64,
    path: &FrictionPath,
    used: &BTreeSet<String>,
    generator: u64,
    particle_density: &dyn Fn(f64) -> Option<f64>,
) -> Option<f64> {
    let (lo, hi) = SCALE_BOUNDS;
    (0..21)
        .map(|k| {
            let m = f64::from((k + 1) / 2) * if k % 2 == 1 { 1.0 } else { -1.0 };
            s + m * SEED_NUDGE
        })
        .filter(|c| (lo..=hi).contains(c))
        .find(|c| {
            !used.contains(&fill_identity(
                &path.at(*c),
                generator,
                particle_density(*c),
            ))
        })
}

/// Checks that a new run's fill is not one already in the file.
pub fn check_new_seed(
    fr: &Friction,
    used: &BTreeSet<String>,
    generator: u64,
    particle_density: Option<f64>,
) -> Result<String, FeederDemError> {
    let seed = fill_identity(fr, generator, particle_density);
    if used.contains(&seed) {
        return Err(FeederDemError::Invalid(format!(
            "a new calibration run at μs cc {:.4}, cs {:.4}, cr {:.4}, μr {:.4}{} would repeat fill seed {seed}, a fill already in the calibration file (the same fill is not an independent sample)",
            fr.mu_s_coal_coal,
            fr.mu_s_coal_steel,
            fr.mu_s_coal_rubber,
            fr.mu_r,
            particle_density
                .map(|r| format!(", ρp {r:.1} kg/m³"))
                .unwrap_or_default()
        )));
    }
    Ok(seed)
}

/// A straight response line F(s) = F0 + b·(s − s̄) fitted by weighted least squares (weights
/// 1/SE², SE floored at [`MIN_SE_KN`]) to the runs within ± 30 % of the target (all runs if
/// fewer than two are), and the scale s* where it crosses the target with its standard
/// error from the fit's covariance (delta method). Each run is a noisy sample of the plateau,
/// so s* pools them instead of trusting the last run alone.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ResponseLine {
    /// Runs used.
    pub n: usize,
    /// Slope dF/ds \[kN per unit s\].
    pub slope_kn: f64,
    /// Its standard error.
    pub slope_se_kn: f64,
    /// Scale where the line crosses the target.
    pub s_star: f64,
    /// Its standard error.
    pub s_star_se: f64,
    /// Standard error of the line at s*, √(var F̄ + (s* − s̄)² var b) = |b|·SE(s*) \[kN\].
    pub shear_se_kn: f64,
    /// χ² per degree of freedom of the runs about the line, Σ w·(F − F̂)² / (n − 2) (NaN for
    /// two runs): ≈ 1 when the runs scatter as their SEs say.
    pub chi2_dof: f64,
}

/// One line on the response fit (for the calibration file and the log).
pub fn response_text(r: Option<&ResponseLine>) -> String {
    match r {
        Some(r) => format!(
            "response line over {} runs (weights 1/SE²): dF/ds {:.1} ± {:.1} kN, crosses {TARGET_SHEAR_KN} kN at s* = {:.4} ± {:.4}, i.e. F(s*) = {TARGET_SHEAR_KN} ± {:.2} kN; {}",
            r.n,
            r.slope_kn,
            r.slope_se_kn,
            r.s_star,
            r.s_star_se,
            r.shear_se_kn,
            if r.chi2_dof.is_finite() {
                format!("χ²/dof {:.2} about the line", r.chi2_dof)
            } else {
                "no χ² (two runs: no degree of freedom about the line)".into()
            }
        ),
        None => "response line: fewer than two runs".into(),
    }
}

/// Smallest standard error a run's weight assumes \[kN\] (a run with a lucky small block SE
/// must not pin the line).
pub const MIN_SE_KN: f64 = 0.5;

/// Fits [`ResponseLine`] to (s, F, SE) points; `None` with fewer than two distinct s.
pub fn response_line(pts: &[(f64, f64, f64)], target: f64) -> Option<ResponseLine> {
    let near: Vec<_> = pts
        .iter()
        .copied()
        .filter(|p| (p.1 - target).abs() <= 0.3 * target)
        .collect();
    let use_pts = if near.len() >= 2 { near } else { pts.to_vec() };
    let w: Vec<f64> = use_pts
        .iter()
        .map(|p| 1.0 / p.2.max(MIN_SE_KN).powi(2))
        .collect();
    let sw: f64 = w.iter().sum();
    let sbar = use_pts.iter().zip(&w).map(|(p, w)| w * p.0).sum::<f64>() / sw;
    let fbar = use_pts.iter().zip(&w).map(|(p, w)| w * p.1).sum::<f64>() / sw;
    let sxx: f64 = use_pts
        .iter()
        .zip(&w)
        .map(|(p, w)| w * (p.0 - sbar).powi(2))
        .sum();
    if use_pts.len() < 2 || sxx.is_nan() || sxx <= 0.0 {
        return None;
    }
    let b = use_pts
        .iter()
        .zip(&w)
        .map(|(p, w)| w * (p.0 - sbar) * (p.1 - fbar))
        .sum::<f64>()
        / sxx;
    if b.abs() < 1e-9 {
        return None;
    }
    // weights are 1/σ²: var(F̄) = 1/Σw, var(b) = 1/Sxx, independent about s̄
    let (var_f, var_b) = (1.0 / sw, 1.0 / sxx);
    let s_star = sbar + (target - fbar) / b;
    let d = s_star - sbar;
    let s_star_se = ((var_f + d * d * var_b) / (b * b)).sqrt();
    Some(ResponseLine {
        n: use_pts.len(),
        slope_kn: b,
        slope_se_kn: var_b.sqrt(),
        s_star,
        s_star_se,
        shear_se_kn: (var_f + d * d * var_b).sqrt(),
        chi2_dof: if use_pts.len() > 2 {
            use_pts
                .iter()
                .zip(&w)
                .map(|(p, w)| w * (p.1 - fbar - b * (p.0 - sbar)).powi(2))
                .sum::<f64>()
                / (use_pts.len() - 2) as f64
        } else {
            f64::NAN
        },
    })
}

impl Settle {
    /// The warning for a fill whose outlet servo ran into its gain bound short of Vf (the
    /// overburden at the outlet not reached: the slice carries the lid's pressure onto the
    /// hopper walls, e.g. when the fill left it too low), so the run's shear is not at the
    /// Roberts overburden.
    pub fn overburden_warning(&self) -> Option<String> {
        super::model::outlet_servo_warning(self.lid_gain, self.outlet_ratio, None)
            .map(|w| format!("WARNING: {w}; this run is not comparable"))
    }
}

/// Prints one run line; `site_density_kg_m3` is the site's stream bulk density the run's
/// stream density is compared with.
pub fn log_run(log: &mut dyn std::io::Write, k: usize, r: &CalRun, site_density_kg_m3: f64) {
    let _ = writeln!(
        log,
        "run {k:>2} ({}{}): μs cc {:.3} cs {:.3} cr {:.3} μr {:.3}, ρp {:.1} kg/m³ -> shear {:.2} ± {:.2} kN (peak {:.2}); belt load {:.1} kN, outlet load {:.1} kN, Fx skirts/hopper/gate {:.1}/{:.1}/{:.1} kN, gate flow {:.0} t/h, stream density {:.0} kg/m³ vs site {:.0} ({:+.1} %); fill {}: lid gain {:.2}, outlet/Vf {:.2}, belt load Δ {:+.1} % /s, lid drift {:.3} m, v_rms {:.3} m/s, max overlap {:.0} % R  [{:.0} s]",
        r.purpose,
        if r.scale.is_finite() {
            format!(" s {:.3}", r.scale)
        } else {
            String::new()
        },
        r.friction.mu_s_coal_coal,
        r.friction.mu_s_coal_steel,
        r.friction.mu_s_coal_rubber,
        r.friction.mu_r,
        r.particle_density_kg_m3,
        r.shear_kn,
        r.shear_se_kn,
        r.peak_kn,
        r.belt_load_kn,
        r.outlet_load_kn,
        r.fx_walls_kn[0],
        r.fx_walls_kn[1],
        r.fx_walls_kn[2],
        r.gate_flow_tph,
        r.stream_density_kg_m3,
        site_density_kg_m3,
        100.0 * (r.stream_density_kg_m3 - site_density_kg_m3) / site_density_kg_m3,
        if r.fill_cached { "cached" } else { "fresh" },
        r.settle.lid_gain,
        r.settle.outlet_ratio,
        100.0 * r.settle.belt_load_change,
        r.settle.lid_drift_m,
        r.settle.rms_speed_m_s,
        100.0 * r.settle.max_overlap_ratio,
        r.wall_s
    );
    if r.outlet_target_kn.is_finite() && r.outlet_load_kn > 0.0 {
        // the shear is the load times the shear zone's equivalent friction
        let _ = writeln!(
            log,
            "        outlet load {:.1} kN = {:.0} % of the servo's target {:.1} kN in the window: μE = shear / load {:.3}, shear at the target load {:.2} kN",
            r.outlet_load_kn,
            100.0 * r.outlet_load_kn / r.outlet_target_kn,
            r.outlet_target_kn,
            r.shear_kn / r.outlet_load_kn,
            r.shear_kn * r.outlet_target_kn / r.outlet_load_kn
        );
    }
    if let Some(w) = r.settle.overburden_warning() {
        let _ = writeln!(log, "        {w}");
    }
}

/// Calibrates along the path μ = s × base (the scenario's `[dem]` μs coal–coal, coal–steel,
/// coal–rubber and μr scaled together; four coefficients, one measured force: the path
/// fixes their ratios). Every candidate fills and settles at its own friction, and a new
/// run never repeats a fill in `used_seeds` (see [`unused_scale`]). The runs are pooled
/// with the earlier runs `prior` in the response line F(s) ([`response_line`]).
///
/// Without earlier runs the search runs s = `start_scale` (default 1), then s from the
/// ratio target/F, then regula falsi inside a bracket or secant steps outside it. With
/// earlier runs every new run goes to s* of the pooled line (or `start_scale` first when
/// given; without a line through them, the search step from them). It stops when a new run lands within ± 2 %, when the pooled line's F(s*) has an
/// SE within ± 2 %, when a step is below the noise, at a bound, or after `max_runs` new
/// runs. `max_runs = 0`: no runs; the earlier runs are re-fitted (none: the calibration
/// file's friction is used as it is). `on_run` sees every new run as soon as it is done.
///
/// With `setup.match_stream_density` every new run (and replicate) is made at its own
/// ρp = ρ_site / φ̂(s) ([`phi_hat`] over the prior and new runs with both densities,
/// [`stream_matched_density`]); a new run counts as within ± 2 % only when its stream
/// density is within ± 2 % of the site's too, the pooled line stops the search only when
/// the latest run's is, and the result carries ρp = ρ_site / φ̂(s*).
pub fn calibrate(
    setup: &CalSetup,
    out_dir: &std::path::Path,
    opts: &SearchOptions,
    prior: &[RunRecord],
    used_seeds: &BTreeSet<String>,
    on_run: &mut dyn FnMut(&CalRun),
    log: &mut dyn std::io::Write,
) -> Result<Calibration, FeederDemError> {
    let (lo, hi) = SCALE_BOUNDS;
    if let Some(s0) = opts.start_scale
        && !(s0.is_finite() && (lo..=hi).contains(&s0))
    {
        return Err(FeederDemError::Invalid(format!(
            "--start-scale {s0}: must be in [{lo}, {hi}] (the search range of the friction scale s, {})",
            setup.path.text()
        )));
    }
    let SearchOptions {
        max_runs, matched, ..
    } = *opts;
    let measure = |r: &CalRun| r.matched_kn(matched);
    let (settings, law, path, times) = (&setup.settings, setup.law, setup.path, setup.times);
    let _ = writeln!(
        log,
        "each run: fresh fill + settle {:.0} s at its own friction{}, ramp {:.0} s, steady {:.0} s, shear mean over the last {:.1} s (SE from {} block means); {}, overburden at the {}; path {}; settings fingerprint {}",
        times.fill_s,
        if setup.match_stream_density {
            " and its own ρp = ρ_site / φ̂(s)"
        } else {
            ""
        },
        times.ramp_s,
        times.steady_s,
        times.window_s,
        times.blocks,
        particle_model_text(settings),
        overburden_text(settings),
        path.text(),
        setup.fingerprint.hash,
    );
    let mut runs: Vec<CalRun> = vec![];
    let tol = TARGET_TOLERANCE * TARGET_SHEAR_KN;
    let site = setup.site_density_kg_m3;
    let stream_ok =
        |q: f64| !setup.match_stream_density || (q - site).abs() <= TARGET_TOLERANCE * site;
    let mut used = used_seeds.clone();
    let mut pts: Vec<(f64, f64, f64)> = prior.iter().filter_map(|r| r.point(matched)).collect();
    let n_prior = pts.len();
    // (s, φ) of the runs with both densities, for ρp = ρ_site / φ̂(s) (--match-stream-density)
    let mut phi_pts = if setup.match_stream_density {
        phi_points(prior)
    } else {
        vec![]
    };
    let stop;
    if max_runs == 0 {
        stop = if n_prior > 0 {
            format!("--max-runs 0: no new runs, the {n_prior} earlier runs re-fitted")
        } else {
            "--max-runs 0: no runs, the calibration file's friction as it is".to_string()
        };
    } else {
        let mut next = first_scale(opts.start_scale, &pts);
        loop {
            let rho_at = |c: f64| identity_density(setup, c, &phi_pts);
            let Some(s) = unused_scale(next, &path, &used, settings.fill_seed, &rho_at) else {
                stop = format!(
                    "every candidate near s = {next:.4} repeats a fill already in the file"
                );
                break;
            };
            if (s - next).abs() > 1e-12 {
                let _ = writeln!(
                    log,
                    "s = {next:.4} would repeat a fill already in the file (fill seed {}): running s = {s:.4}",
                    fill_identity(&path.at(next), settings.fill_seed, rho_at(next))
                );
            }
            let fr = path.at(s);
            let (st, rho) = density_for_run(setup, s, &phi_pts, log)?;
            let seed = check_new_seed(&fr, &used, settings.fill_seed, rho)?;
            let mut r = calibration_run(&st, law, &fr, &times, out_dir, "search", s)?;
            mark_stream_matched(setup, &mut r, &mut phi_pts);
            log_run(log, runs.len() + 1, &r, setup.site_density_kg_m3);
            used.insert(seed);
            let (f, se) = r.matched(matched);
            pts.push((s, f, se));
            on_run(&r);
            runs.push(r);
            // with --match-stream-density a run counts only with its stream density within
            // ± 2 % of the site's too
            let new_best = runs
                .iter()
                .filter(|r| stream_ok(r.stream_density_kg_m3))
                .map(|r| (measure(r) - TARGET_SHEAR_KN).abs())
                .fold(f64::INFINITY, f64::min);
            let last_stream_ok = runs
                .last()
                .is_some_and(|r| stream_ok(r.stream_density_kg_m3));
            let line = adopted_line(&pts, TARGET_SHEAR_KN);
            if let Some(l) = line {
                let _ = writeln!(log, "  pooled: {}", response_text(Some(&l)));
            }
            if new_best <= tol {
                stop = if setup.match_stream_density {
                    "a new run within ± 2 % in shear and in stream density".into()
                } else {
                    "a new run within ± 2 %".into()
                };
                break;
            }
            // with --match-stream-density the pooled line stops the search only once the
            // latest run's stream confirms its ρp (within ± 2 % of the site's)
            if let Some(l) =
                line.filter(|l| pts.len() >= 3 && l.shear_se_kn <= tol && last_stream_ok)
            {
                stop = format!(
                    "pooled over {} runs: F(s*) = {TARGET_SHEAR_KN} ± {:.2} kN, within ± 2 %{}",
                    l.n,
                    l.shear_se_kn,
                    if setup.match_stream_density {
                        ", the last run's stream density within ± 2 % of the site's"
                    } else {
                        ""
                    }
                );
                break;
            }
            if runs.len() >= max_runs {
                stop = format!("--max-runs {max_runs} reached");
                break;
            }
            next = match line.filter(|_| n_prior > 0) {
                Some(l) => l.s_star,
                None => match search_step(&pts) {
                    Ok(x) => x,
                    Err(why) => {
                        stop = why;
                        break;
                    }
                },
            };
        }
    }
    let mut stop = stop;
    if opts.replicates > 0 {
        let mut state = SearchState { used, pts, phi_pts };
        let reps = replicate_runs(setup, opts, out_dir, log, &mut state, &mut *on_run)?;
        (pts, phi_pts) = (state.pts, state.phi_pts);
        stop = format!(
            "{stop}; then {} replicate{} at s = {:.4}",
            reps.len(),
            if reps.len() == 1 { "" } else { "s" },
            reps.first().map_or(f64::NAN, |r| r.scale)
        );
        runs.extend(reps);
    }
    let line = response_line(&pts, TARGET_SHEAR_KN);
    let adopted = adopted_line(&pts, TARGET_SHEAR_KN);
    let mut q = pts.clone();
    q.sort_by(|a, b| {
        (a.1 - TARGET_SHEAR_KN)
            .abs()
            .total_cmp(&(b.1 - TARGET_SHEAR_KN).abs())
    });
    // secant through the run nearest the target and the next nearest at another s
    // (replicates share their s)
    let slope = q
        .iter()
        .skip(1)
        .find(|p| (p.0 - q[0].0).abs() > 1e-9)
        .map_or(f64::NAN, |p| (p.1 - q[0].1) / (p.0 - q[0].0));
    let (scale, scale_se, shear, se, friction) = match (adopted, q.first()) {
        (Some(l), _) => (
            l.s_star,
            l.s_star_se,
            TARGET_SHEAR_KN,
            l.shear_se_kn,
            path.at(l.s_star),
        ),
        (None, Some(p)) => (p.0, f64::NAN, p.1, p.2, path.at(p.0)),
        (None, None) => {
            let f = read_calibration(&setup.file)?;
            (path.scale_of(&f), f64::NAN, f64::NAN, f64::NAN, f)
        }
    };
    if let (None, Some(l)) = (adopted, line) {
        let _ = writeln!(
            log,
            "the response line does not calibrate (slope {:.1} kN, s* {:.3} outside [{lo}, {hi}] or slope ≤ 0): the run nearest the target is used",
            l.slope_kn, l.s_star
        );
    }
    let (particle_density, stream_match) = match phi_hat(&phi_pts, scale) {
        Some(phi) if setup.match_stream_density => {
            let rho = stream_matched_density(site, Some(phi), setup.settings.coal_density_kg_m3())?;
            // the pooled run nearest s* (in s) that recorded its stream density
            let nearest = prior
                .iter()
                .filter_map(|r| Some((r.scale, r.stream_density_kg_m3?)))
                .chain(runs.iter().map(|r| (r.scale, r.stream_density_kg_m3)))
                .filter(|p| p.1.is_finite())
                .min_by(|a, b| (a.0 - scale).abs().total_cmp(&(b.0 - scale).abs()));
            let m = StreamMatch {
                target_kg_m3: site,
                packing_fraction: phi,
                runs: phi_pts.len(),
                nearest_run: nearest,
                within_tolerance: nearest.is_some_and(|p| stream_ok(p.1)),
            };
            let _ = writeln!(log, "{}", stream_match_text(rho, &m));
            (Some(rho), Some(m))
        }
        _ => (None, None),
    };
    let _ = writeln!(log, "search stopped: {stop}");
    Ok(Calibration {
        target: matched.short(),
        path,
        scale,
        scale_se,
        friction,
        shear_kn: shear,
        shear_se_kn: se,
        within_tolerance: (if adopted.is_some() {
            se <= tol
        } else {
            (shear - TARGET_SHEAR_KN).abs() <= tol
        }) && stream_match.is_none_or(|m| m.within_tolerance),
        stop,
        times,
        runs,
        prior: prior.to_vec(),
        slope_kn_per_scale: slope,
        response: line,
        particle_density_kg_m3: particle_density,
        stream_match,
    })
}

/// One line on the stream-density match (log and calibration file note).
pub fn stream_match_text(rho_kg_m3: f64, m: &StreamMatch) -> String {
    format!(
        "particle density ρp = {rho_kg_m3:.1} kg/m³ = site stream {:.0} kg/m³ / φ̂(s*) {:.4} (φ = stream density / ρp, {}); {}",
        m.target_kg_m3,
        m.packing_fraction,
        if m.runs == 1 {
            "of the one run".to_string()
        } else {
            format!(
                "{} runs: their mean below an s span of 0.3, else their least-squares line",
                m.runs
            )
        },
        match m.nearest_run {
            Some((s, q)) => format!(
                "the run nearest s* (s {s:.4}) streams at {q:.0} kg/m³ ({:+.1} %, {})",
                100.0 * (q - m.target_kg_m3) / m.target_kg_m3,
                if m.within_tolerance {
                    "within ± 2 %"
                } else {
                    "NOT within ± 2 %"
                }
            ),
            None => "no run recorded its stream density".into(),
        }
    )
}

/// The state of a search that the replicates carry on.
#[derive(Debug, Clone, Default)]
pub struct SearchState {
    /// Identities of the fills already made ([`fill_identity`]): a new run repeats none.
    pub used: BTreeSet<String>,
    /// (s, matched force, SE) of every pooled run.
    pub pts: Vec<(f64, f64, f64)>,
    /// (s, φ = ρ_stream / ρp) of the pooled runs with both densities (`--match-stream-density`).
    pub phi_pts: Vec<(f64, f64)>,
}

/// Replicates after the search (`--replicates N`): N runs at the fitted s* of the pooled line
/// (else at the run nearest the target), rounded to 4 decimals, each from its own fill
/// generator seed ([`replicate_seed`], skipping any fill already in the file). Each is a
/// fresh fill of the same settings and friction, so their spread is the fill-to-fill scatter
/// that the block SE of one run (a time average over one packing) does not see. Logs each
/// against the line's prediction before the replicates, and with two or more their SD against
/// their mean block SE. The replicates are pooled like any run.
pub fn replicate_runs(
    setup: &CalSetup,
    opts: &SearchOptions,
    out_dir: &Path,
    log: &mut dyn std::io::Write,
    state: &mut SearchState,
    on_run: &mut dyn FnMut(&CalRun),
) -> Result<Vec<CalRun>, FeederDemError> {
    let SearchState { used, pts, phi_pts } = state;
    let before = adopted_line(pts, TARGET_SHEAR_KN);
    let s = match before {
        Some(l) => l.s_star,
        None => pts
            .iter()
            .min_by(|a, b| {
                (a.1 - TARGET_SHEAR_KN)
                    .abs()
                    .total_cmp(&(b.1 - TARGET_SHEAR_KN).abs())
            })
            .map(|p| p.0)
            .ok_or_else(|| {
                FeederDemError::Invalid(
                    "--replicates: no run to replicate (no earlier run pooled and no new run made); give --max-runs 1 or more"
                        .into(),
                )
            })?,
    };
    let s = round4(s);
    let fr = setup.path.at(s);
    let _ = writeln!(
        log,
        "replicates: {} fresh fills at s = {s:.4} from their own generator seeds (fill-to-fill scatter)",
        opts.replicates
    );
    let mut reps: Vec<CalRun> = vec![];
    let mut k = 0u64;
    while reps.len() < opts.replicates {
        k += 1;
        let g = replicate_seed(k);
        let id = fill_identity(&fr, g, identity_density(setup, s, phi_pts));
        if used.contains(&id) {
            continue; // this replicate is already in the file: the next seed
        }
        let (mut st, _) = density_for_run(setup, s, phi_pts, log)?;
        st.fill_seed = g;
        let mut r = calibration_run(&st, setup.law, &fr, &setup.times, out_dir, "replicate", s)?;
        mark_stream_matched(setup, &mut r, phi_pts);
        log_run(log, reps.len() + 1, &r, setup.site_density_kg_m3);
        let (f, f_se) = r.matched(opts.matched);
        if let Some(l) = before {
            let _ = writeln!(
                log,
                "  replicate {k} (generator seed {g:016x}): {f:.2} ± {:.2} kN vs the line before the replicates, {TARGET_SHEAR_KN:.2} ± {:.2} kN at s*: {:+.1} combined SE",
                f_se,
                l.shear_se_kn,
                (f - TARGET_SHEAR_KN) / f_se.hypot(l.shear_se_kn)
            );
        }
        used.insert(id);
        pts.push((s, f, f_se));
        on_run(&r);
        reps.push(r);
    }
    if let Some(sc) = fill_scatter(&reps, opts.matched) {
        let _ = writeln!(
            log,
            "fill-to-fill scatter at s = {s:.4}: mean {:.2} kN, SD {:.2} kN over {} fills vs their mean block SE {:.2} kN (SD/SE {:.2}: {})",
            sc.mean_kn,
            sc.sd_kn,
            reps.len(),
            sc.block_se_kn,
            sc.sd_kn / sc.block_se_kn,
            if sc.sd_kn > 2.0 * sc.block_se_kn {
                "the packing scatters more than one run's time average; a run's SE understates its error"
            } else {
                "consistent with the block SE of one run"
            }
        );
    }
    Ok(reps)
}

/// Spread of replicate runs ([`replicate_runs`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FillScatter {
    /// Mean matched force \[kN\].
    pub mean_kn: f64,
    /// Sample standard deviation between the fills \[kN\].
    pub sd_kn: f64,
    /// Mean block SE of the runs \[kN\].
    pub block_se_kn: f64,
}

/// The spread of `reps` (None for fewer than two).
pub fn fill_scatter(reps: &[CalRun], m: Matched) -> Option<FillScatter> {
    if reps.len() < 2 {
        return None;
    }
    let f: Vec<f64> = reps.iter().map(|r| r.matched_kn(m)).collect();
    let n = f.len() as f64;
    let mean = f.iter().sum::<f64>() / n;
    let var = f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    Some(FillScatter {
        mean_kn: mean,
        sd_kn: var.sqrt(),
        block_se_kn: reps.iter().map(|r| r.matched(m).1).sum::<f64>() / n,
    })
}

/// A new run of this invocation as a file record.
pub fn record_of(r: &CalRun, fingerprint: &str, made_by: &str) -> RunRecord {
    RunRecord {
        scale: (r.scale * 1e6).round() / 1e6,
        mu_s_coal_coal: round4(r.friction.mu_s_coal_coal),
        mu_s_coal_steel: round4(r.friction.mu_s_coal_steel),
        mu_s_coal_rubber: round4(r.friction.mu_s_coal_rubber),
        mu_r: round4(r.friction.mu_r),
        shear_kn: round2(r.shear_kn),
        shear_se_kn: round2(r.shear_se_kn),
        peak_kn: Some(round2(r.peak_kn)),
        particle_density_kg_m3: r
            .particle_density_kg_m3
            .is_finite()
            .then(|| round1(r.particle_density_kg_m3)),
        stream_density_kg_m3: r
            .stream_density_kg_m3
            .is_finite()
            .then(|| round1(r.stream_density_kg_m3)),
        outlet_load_kn: r
            .outlet_load_kn
            .is_finite()
            .then(|| round2(r.outlet_load_kn)),
        outlet_target_kn: r
            .outlet_target_kn
            .is_finite()
            .then(|| round2(r.outlet_target_kn)),
        wall_s: r.wall_s.round(),
        fill_seed: fill_identity(
            &r.friction,
            r.generator_seed,
            r.stream_matched.then_some(r.particle_density_kg_m3),
        ),
        generator_seed: (r.generator_seed != DEFAULT_FILL_SEED).then_some(r.generator_seed),
        fingerprint: Some(fingerprint.to_string()),
        made_by: made_by.to_string(),
        pooled: true,
        skipped_because: String::new(),
        fingerprint_vouched_by: String::new(),
    }
}

/// Header of the calibration file.
const FILE_HEADER: &str = "# DEM friction calibrated to the site shear force (written by `feeder calibrate`).\n\
# μ = s* × base: s* where the weighted response line over the pooled runs crosses 90.89 kN.\n\
# [[run]]: every run (old and new). scale = s; shear_kn ± shear_se_kn = plateau mean ± SE; peak_kn = start-up peak;\n\
# outlet_load_kn / outlet_target_kn = the window's mean load through the outlet / the servo's target (--match target-load);\n\
# fill_seed = the fill's identity (same seed + same fingerprint = the same fill); fingerprint = the model settings\n\
# ([fingerprints.<hash>] lists them); made_by = the invocation that made the run; pooled = in the fit above.\n";

/// Writes the calibration file: the fitted friction, the note, every run in `records` and
/// the settings of every fingerprint they name (from `fingerprints`).
pub fn write_calibration(
    path: &std::path::Path,
    c: &Calibration,
    scenario_note: &str,
    records: &[RunRecord],
    fingerprints: &BTreeMap<String, BTreeMap<String, String>>,
) -> Result<(), FeederDemError> {
    let pooled = records.iter().filter(|r| r.pooled).count();
    let fitted = c.response.is_some() && c.scale_se.is_finite();
    let stored = as_stored(&c.friction);
    let f = CalibrationFile {
        mu_s_coal_coal: stored.mu_s_coal_coal,
        mu_s_coal_steel: stored.mu_s_coal_steel,
        mu_s_coal_rubber: stored.mu_s_coal_rubber,
        mu_r: stored.mu_r,
        scale: Some(round4(c.scale)),
        scale_se: fitted.then(|| round4(c.scale_se)),
        particle_density_kg_m3: c.particle_density_kg_m3,
        stream_density_target_kg_m3: c.stream_match.map(|m| m.target_kg_m3),
        note: format!(
            "feeder calibrate ({}): CV014 after alteration, {} matched to {TARGET_SHEAR_KN} kN ± 2 % (reference-data §4); {scenario_note}; \
             path {}; {} of the {} runs listed pooled \
             ({} new in this invocation); fitted s = {:.4}{}: {} {:.2} ± {:.2} kN ({}); search stopped: {}; each run: fresh fill \
             at its own friction ({:.0} s settle), {:.0} s ramp, {:.0} s steady, mean over the last {:.1} s ± SE of {} blocks; {}{}",
            today(),
            c.target,
            c.path.text(),
            pooled,
            records.len(),
            c.runs.len(),
            c.scale,
            if fitted {
                format!(" ± {:.4}", c.scale_se)
            } else {
                String::new()
            },
            if fitted {
                "response line at s*"
            } else {
                "the run nearest the target"
            },
            c.shear_kn,
            c.shear_se_kn,
            if c.within_tolerance {
                "within ± 2 %"
            } else {
                "NOT within ± 2 %"
            },
            c.stop,
            c.times.fill_s,
            c.times.ramp_s,
            c.times.steady_s,
            c.times.window_s,
            c.times.blocks,
            response_text(c.response.as_ref()),
            match (c.particle_density_kg_m3, c.stream_match) {
                (Some(rho), Some(m)) => format!(
                    "; --match-stream-density: each run at its own ρp = {:.0} / φ̂(s), so that its stream past the gate has the site's bulk density (seed 9.1/9.4); {}; ρp is applied with the friction wherever this file is read",
                    m.target_kg_m3,
                    stream_match_text(rho, &m)
                ),
                _ => String::new(),
            },
        ),
        runs: vec![],
        run: records.to_vec(),
        fingerprints: fingerprints
            .iter()
            .filter(|(h, _)| records.iter().any(|r| r.fingerprint.as_ref() == Some(*h)))
            .map(|(h, m)| (h.clone(), m.clone()))
            .collect(),
    };
    let text = format!(
        "{FILE_HEADER}{}",
        toml::to_string(&f).map_err(|e| io_err(path, e))?
    );
    std::fs::write(path, text).map_err(|e| io_err(path, e))
}

/// UTC time (YYYY-MM-DD hh:mm:ss) from the system clock.
pub fn now_utc() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let t = secs.rem_euclid(86_400);
    format!(
        "{} {:02}:{:02}:{:02}",
        date_of_unix(secs),
        t / 3600,
        t / 60 % 60,
        t % 60
    )
}

/// Today's date (UTC, YYYY-MM-DD) from the system clock.
pub fn today() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    date_of_unix(secs)
}

/// UTC date (YYYY-MM-DD) of a Unix time \[s\] (civil-from-days, H. Hinnant).
pub fn date_of_unix(secs: i64) -> String {
    let z = secs.div_euclid(86_400) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    format!("{:04}-{:02}-{:02}", if m <= 2 { y + 1 } else { y }, m, d)
}

fn round4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

/// The friction as the calibration file stores it (4 decimals): what every scenario that reads
/// the file runs, so the capacity predictions and the load curve are made at it too.
fn as_stored(fr: &Friction) -> Friction {
    Friction {
        mu_s_coal_coal: round4(fr.mu_s_coal_coal),
        mu_s_coal_steel: round4(fr.mu_s_coal_steel),
        mu_s_coal_rubber: round4(fr.mu_s_coal_rubber),
        mu_r: round4(fr.mu_r),
    }
}

/// `x` rounded to 0.01 (kN in the run records).
fn round2(x: f64) -> f64 {
    (x * 100.0).round() / 100.0
}

fn round1(x: f64) -> f64 {
    (x * 10.0).round() / 10.0
}

/// The particles of a run in words, for the calibration file and the load curve: the fine
/// layer (spheres or 3-sphere clumps, its radius and depth, or "through the slice"), the
/// coarse particles above it and whether the slice is resupplied.
pub fn particle_model_text(st: &DemSettings) -> String {
    let shape = st.fine_shape.text();
    let mut t = if st.fine_layer_m >= st.slice_height_m {
        format!(
            "fine {shape} R {} m through the {} m slice",
            st.fine_radius_m, st.slice_height_m
        )
    } else {
        format!(
            "fine {shape} R {} m up to {} m above the outlet, spheres R {} m above (slice {} m)",
            st.fine_radius_m, st.fine_layer_m, st.coarse_radius_m, st.slice_height_m
        )
    };
    t.push_str(&format!(
        " (fine radii {:.3}–{:.3} m)",
        st.fine_radius_m * (1.0 - st.radius_spread),
        st.fine_radius_m
    ));
    if st.fill_top_up {
        t.push_str(", topped up in the fill");
    }
    if st.resupply {
        t.push_str(", resupplied from above");
    }
    if st.cohesion_energy_density_j_m3 > 0.0 {
        t.push_str(&format!(
            ", coal–coal cohesion k {:.3e} J/m³",
            st.cohesion_energy_density_j_m3
        ));
    }
    t
}

/// The source line of the DEM load surrogate: run file, date, settings, friction, result.
fn surrogate_source(st: &DemSettings, fr: &Friction, csv: &Path, steady_kn: f64) -> String {
    format!(
        "the CV014 start-up run {} of `feeder calibrate` on {} (fill {:.0} s, ramp 0 → {} m/s over {:.0} s, steady {:.0} s; {}, overburden at the {}) at μs coal-coal {:.3}, coal-steel {:.3}, coal-rubber {:.3}, μr {:.3}; steady shear there {:.2} kN vs site {TARGET_SHEAR_KN} kN ({:+.1} %)",
        csv.display(),
        today(),
        st.fill_time_s,
        st.belt_speed_m_s,
        st.ramp_time_s,
        st.steady_time_s,
        particle_model_text(st),
        if st.overburden_at_outlet {
            "outlet"
        } else {
            "lid"
        },
        fr.mu_s_coal_coal,
        fr.mu_s_coal_steel,
        fr.mu_s_coal_rubber,
        fr.mu_r,
        steady_kn,
        100.0 * (steady_kn - TARGET_SHEAR_KN) / TARGET_SHEAR_KN
    )
}

/// Declares the particle model's `[dem]` keys once: the list [`PARTICLE_MODEL_KEYS`] and
/// [`carry_particle_model`], which copies them from one table to another.
macro_rules! particle_model_keys {
    ($($k:ident),* $(,)?) => {
        /// The `[dem]` keys of the particle model carried from the calibrated scenario to
        /// every feeder of the blind predictions ([`prediction_dem`]): the particles and their
        /// boundary model (sizes, layers, shape, stiffness, time step, overburden, slice,
        /// resupply, density), not a feeder's geometry.
        pub const PARTICLE_MODEL_KEYS: &[&str] = &[$(stringify!($k)),*];

        /// Sets every [`PARTICLE_MODEL_KEYS`] key of `to` to its value in `from`; returns
        /// `key old → new` for each key that changed.
        fn carry_particle_model(to: &mut DemTable, from: &DemTable) -> Vec<String> {
            fn show<T: std::fmt::Debug>(v: &Option<T>) -> String {
                v.as_ref().map_or("(default)".into(), |x| format!("{x:?}"))
            }
            let mut diff = vec![];
            $(
                if to.$k != from.$k {
                    diff.push(format!("{} {} → {}", stringify!($k), show(&to.$k), show(&from.$k)));
                    to.$k = from.$k.clone();
                }
            )*
            diff
        }
    };
}

particle_model_keys!(
    fidelity,
    slice_height_m,
    fine_layer_m,
    fine_radius_m,
    coarse_radius_m,
    radius_spread,
    overburden,
    overburden_factor,
    overburden_at,
    fine_particles,
    time_step_fraction,
    coal_shear_modulus_pa,
    resupply,
    particle_density_kg_m3,
    cohesion_energy_density_j_m3,
    fill_top_up,
);

/// The `[dem]` table of a feeder's blind capacity prediction: the feeder's own table `own`
/// with the calibrated scenario's particle model ([`PARTICLE_MODEL_KEYS`] of `calibrated`,
/// a key it leaves out left out too, i.e. the default), the calibrated ρp `rho` when the
/// calibration fitted one (`--match-stream-density`; else the calibrated scenario's own),
/// the calibrated friction and no calibration file. Also returns `key own → carried` for
/// every carried key whose value differs from the feeder's own.
pub fn prediction_dem(
    calibrated: &DemTable,
    friction: &Friction,
    rho: Option<f64>,
    own: &DemTable,
) -> (DemTable, Vec<String>) {
    let mut d = own.clone();
    let mut from = calibrated.clone();
    if rho.is_some() {
        from.particle_density_kg_m3 = rho;
    }
    let diff = carry_particle_model(&mut d, &from);
    d.mu_s_coal_coal = Some(friction.mu_s_coal_coal);
    d.mu_s_coal_steel = Some(friction.mu_s_coal_steel);
    d.mu_s_coal_rubber = Some(friction.mu_s_coal_rubber);
    d.mu_r = Some(friction.mu_r);
    d.calibration_file = Some(String::new());
    (d, diff)
}

/// One line of the blind-capacity table.
struct CapacityLine {
    /// Case name.
    name: String,
    /// Site capacity \[t/h\].
    site_tph: Option<f64>,
    /// reference-data §5 plug-flow estimate \[t/h\].
    plug_tph: Option<f64>,
    /// Skirt channel full at belt speed \[t/h\].
    channel_tph: f64,
    /// Side height at the gate \[m\].
    side_m: f64,
    /// The start-up run (capacity, stream past the gate).
    run: RunSummary,
}

use super::DemTable;

/// Options of `feeder calibrate`.
#[derive(Debug, Clone, Default)]
pub struct CalibrateArgs {
    /// Scenario TOML (None: the built-in CV014 after alteration).
    pub scenario: Option<PathBuf>,
    /// Output folder (default out/calibrate).
    pub out_dir: Option<PathBuf>,
    /// Most new search runs; 0: re-fit the earlier runs (none: the calibration file's
    /// friction as it is).
    pub max_runs: usize,
    /// Skip the three blind capacity predictions.
    pub skip_capacities: bool,
    /// Also replace models/load_surrogate.toml with the DEM-calibrated curve.
    pub write_surrogate: bool,
    /// The force matched to the site shear (None: the scenario's `[dem] calibration_match`,
    /// else the plateau).
    pub matched: Option<Matched>,
    /// Friction scale s of the first new run (None: s* of the pooled earlier runs, or 1 =
    /// the scenario's base friction without them).
    pub start_scale: Option<f64>,
    /// More calibration files whose runs are merged (besides the calibration file itself).
    pub merge: Vec<PathBuf>,
    /// Fresh start: pool no earlier run; the file written holds only the new runs (the old
    /// file is copied to OUT/dem_calibration.before-no-merge.toml).
    pub no_merge: bool,
    /// Also pool runs without a settings fingerprint (older files) — the user vouches they
    /// were made with the current settings; they must still lie on the friction path.
    pub merge_unfingerprinted: bool,
    /// Replicate runs at the fitted s* after the search ([`SearchOptions::replicates`]).
    pub replicates: usize,
    /// Fit the particle density together with the friction scale: each run's ρp is
    /// ρ_site / φ̂(s) ([`stream_matched_density`]), so that the stream past the gate has the
    /// site's bulk density (`outlet.bulk_density_kg_m3`) while s matches the shear; the runs
    /// get their own fingerprint ([`Fingerprint::with_stream_matching`]).
    pub match_stream_density: bool,
    /// Steady running of each blind capacity prediction after the ramp \[s\] (None:
    /// [`PREDICTION_STEADY_S`]).
    pub prediction_steady_s: Option<f64>,
}

/// Steady running of a blind capacity prediction after its ramp \[s\]: its gate flow is
/// measured over the last 4 s ([`super::run::steady_window`]), after the ≈ 4 s in which the
/// stream past the gate densifies (the shipped scenarios' own 4 s measure from 1 s after the
/// ramp, inside that transient).
pub const PREDICTION_STEADY_S: f64 = 8.0;

/// The merged earlier runs, the seeds of the fills already made with the current settings,
/// and the settings of every fingerprint named.
pub type EarlierRuns = (
    Merged,
    BTreeSet<String>,
    BTreeMap<String, BTreeMap<String, String>>,
);

/// The earlier runs of a calibration: read from the calibration file (unless `no_merge`)
/// and every `merge` file, merged by [`merge_runs`]; with the seeds of every fill in them
/// made with the current (or no recorded) settings, which a new run must not repeat, and
/// the settings of every fingerprint named. `made_by`: this invocation.
pub fn earlier_runs(
    a: &CalibrateArgs,
    matched: Matched,
    setup: &CalSetup,
    made_by: &str,
) -> Result<EarlierRuns, FeederDemError> {
    if a.no_merge && !a.merge.is_empty() {
        return Err(FeederDemError::Invalid(
            "--no-merge and --merge FILE contradict each other: --no-merge pools no earlier run"
                .into(),
        ));
    }
    if a.no_merge && a.merge_unfingerprinted {
        return Err(FeederDemError::Invalid(
            "--no-merge and --merge-unfingerprinted contradict each other: --no-merge pools no earlier run"
                .into(),
        ));
    }
    let mut sources = vec![];
    let same = |p: &Path| std::fs::canonicalize(p).ok() == std::fs::canonicalize(&setup.file).ok();
    if !a.no_merge && setup.file.exists() {
        sources.push(read_runs(&setup.file, &setup.path.base, true)?);
    }
    for f in &a.merge {
        if !f.exists() {
            return Err(FeederDemError::Invalid(format!(
                "--merge {}: no such file",
                f.display()
            )));
        }
        if same(f) && setup.file.exists() {
            continue; // the calibration file itself is read above
        }
        sources.push(read_runs(f, &setup.path.base, false)?);
    }
    let merged = merge_runs(
        &sources,
        &setup.fingerprint,
        &setup.path,
        a.merge_unfingerprinted.then_some(made_by),
        matched,
    );
    let used = sources
        .iter()
        .flat_map(|s| &s.records)
        .filter(|r| {
            r.fingerprint
                .as_ref()
                .is_none_or(|h| *h == setup.fingerprint.hash)
        })
        .map(|r| r.fill_seed.clone())
        .collect();
    let mut fps: BTreeMap<String, BTreeMap<String, String>> =
        sources.into_iter().flat_map(|s| s.fingerprints).collect();
    fps.insert(
        setup.fingerprint.hash.clone(),
        setup.fingerprint.fields.clone(),
    );
    Ok((merged, used, fps))
}

/// The report lines of the skipped runs: runs of one file skipped for the same reason share
/// a line that lists their scales (a file of another model's runs prints one line, not one
/// per run).
fn skipped_lines(skipped: &[(String, RunRecord)]) -> Vec<String> {
    let mut groups: Vec<(&str, &str, Vec<f64>)> = vec![];
    for (file, r) in skipped {
        match groups
            .iter_mut()
            .find(|g| g.0 == file.as_str() && g.1 == r.skipped_because.as_str())
        {
            Some(g) => g.2.push(r.scale),
            None => groups.push((file.as_str(), r.skipped_because.as_str(), vec![r.scale])),
        }
    }
    groups
        .into_iter()
        .map(|(file, why, s)| {
            let scales = s
                .iter()
                .map(|x| format!("{x:.4}"))
                .collect::<Vec<_>>()
                .join(", ");
            match s.len() {
                1 => format!("skipped s {scales} ({file}): {why}"),
                n => format!("skipped {n} runs, s {scales} ({file}): {why}"),
            }
        })
        .collect()
}

/// The force matched: `--match` when given, else the scenario's `[dem] calibration_match`,
/// else the plateau; with where it came from, for the report.
pub fn matched_quantity(
    given: Option<Matched>,
    s: &Scenario,
) -> Result<(Matched, &'static str), FeederDemError> {
    if let Some(m) = given {
        return Ok((m, ""));
    }
    let stated = match &s.dem {
        Some(d) => d.calibration_match().map_err(|e| {
            FeederDemError::Invalid(format!("{} = {}: {}", e.key, e.value, e.reason))
        })?,
        None => None,
    };
    Ok(match stated {
        Some(m) => (m, " (`[dem] calibration_match` of the scenario)"),
        None => (Matched::Plateau, ""),
    })
}

/// `feeder calibrate [SCENARIO]`: calibration on CV014 (or the given scenario), pooled with
/// the earlier runs, the calibration file, then the blind capacity predictions of the three
/// built-in cases.
pub fn cli(a: &CalibrateArgs, out: &mut dyn std::io::Write) -> Result<(), FeederDemError> {
    let CalibrateArgs {
        max_runs,
        skip_capacities,
        write_surrogate,
        start_scale,
        replicates,
        ..
    } = *a;
    // checked before any run, so a bad value costs no calibration time
    let prediction_steady_s = a.prediction_steady_s.unwrap_or(PREDICTION_STEADY_S);
    if !(prediction_steady_s.is_finite() && prediction_steady_s > 0.0) {
        return Err(FeederDemError::Invalid(format!(
            "--prediction-steady {prediction_steady_s}: the steady running of a capacity prediction must be a positive number of seconds"
        )));
    }
    let out_dir = a.out_dir.clone();
    let s = super::cli::load_scenario(a.scenario.as_deref())?;
    let (matched, matched_from) = matched_quantity(a.matched, &s)?;
    let setup = CalSetup::with_mode(&s, a.match_stream_density)?;
    let made_by = format!(
        "{} UTC: feeder {}",
        now_utc(),
        std::env::args().skip(1).collect::<Vec<_>>().join(" ")
    );
    let (merged, used, fingerprints) = earlier_runs(a, matched, &setup, &made_by)?;
    let dir = out_dir.unwrap_or_else(|| PathBuf::from("out/calibrate"));
    std::fs::create_dir_all(&dir).map_err(|e| io_err(&dir, e))?;
    let _ = writeln!(
        out,
        "calibrating {} to the site shear force {TARGET_SHEAR_KN} kN ± 2 % (reference-data §4)",
        s.meta.name
    );
    if matched == Matched::TargetLoad && !setup.settings.overburden_at_outlet {
        return Err(FeederDemError::Invalid(format!(
            "--match target-load: {} has no outlet servo (`[dem] overburden_at = \"outlet\"`), so no target load to match at",
            s.meta.name
        )));
    }
    let _ = writeln!(out, "matched quantity: {}{matched_from}", matched.text());
    if setup.match_stream_density {
        let _ = writeln!(
            out,
            "--match-stream-density: and the stream's bulk density past the gate to the site's {:.0} kg/m³ ± 2 % (seed 9.1/9.4), each run at ρp = {:.0} / φ̂(s) (φ = ρ_stream / ρp of the runs so far)",
            setup.site_density_kg_m3, setup.site_density_kg_m3
        );
    }
    if a.no_merge {
        let _ = writeln!(out, "--no-merge: no earlier run pooled");
    } else {
        let _ = writeln!(
            out,
            "earlier runs: {} merged, {} skipped",
            merged.pooled.len(),
            merged.skipped.len()
        );
        for r in &merged.pooled {
            // the matched force beside the plateau when they differ (--match peak / target-load)
            let also = match (matched, r.point(matched)) {
                (Matched::Plateau, _) | (_, None) => String::new(),
                (m, Some((_, f, se))) => format!(", {} {f:.2} ± {se:.2} kN", m.short()),
            };
            let _ = writeln!(
                out,
                "  merged  s {:.4}: {:.2} ± {:.2} kN{also} (fill {}; {})",
                r.scale, r.shear_kn, r.shear_se_kn, r.fill_seed, r.made_by
            );
        }
        for line in skipped_lines(&merged.skipped) {
            let _ = writeln!(out, "  {line}");
        }
    }
    let opts = SearchOptions {
        max_runs,
        matched,
        start_scale,
        replicates,
    };
    // every new run is saved as soon as it is done, so that a failure later in the search
    // loses none: `--max-runs 0 --merge OUT/calibration_runs.toml` pools them
    let partial = dir.join("calibration_runs.toml");
    let mut done: Vec<RunRecord> = vec![];
    let mut save = |r: &CalRun| {
        done.push(record_of(r, &setup.fingerprint.hash, &made_by));
        let f = CalibrationFile {
            mu_s_coal_coal: round4(r.friction.mu_s_coal_coal),
            mu_s_coal_steel: round4(r.friction.mu_s_coal_steel),
            mu_s_coal_rubber: round4(r.friction.mu_s_coal_rubber),
            mu_r: round4(r.friction.mu_r),
            note: format!(
                "the new runs of `{made_by}` so far (μ above: its last run, not a fit); pool them with `feeder calibrate --max-runs 0 --merge {}`",
                partial.display()
            ),
            run: done.clone(),
            fingerprints: [(
                setup.fingerprint.hash.clone(),
                setup.fingerprint.fields.clone(),
            )]
            .into(),
            ..Default::default()
        };
        if let Ok(t) = toml::to_string(&f) {
            let _ = std::fs::write(&partial, t);
        }
    };
    let c = calibrate(
        &setup,
        &dir.join("cv014"),
        &opts,
        &merged.pooled,
        &used,
        &mut save,
        out,
    )?;
    let st = &setup.settings;
    let note = format!(
        "coal G {:.0e} Pa, {}, overburden at the {}",
        st.coal_shear_modulus_pa,
        particle_model_text(st),
        overburden_text(st)
    );
    let mut records = merged.keep.clone();
    records.extend(
        c.runs
            .iter()
            .map(|r| record_of(r, &setup.fingerprint.hash, &made_by)),
    );
    // new runs: always written; no new runs: rewritten when the pooled earlier runs re-fit
    let write = !c.runs.is_empty() || (!merged.pooled.is_empty() && c.response.is_some());
    let path = &setup.file;
    if write {
        if a.no_merge && path.exists() {
            let bak = dir.join("dem_calibration.before-no-merge.toml");
            std::fs::copy(path, &bak).map_err(|e| io_err(&bak, e))?;
            let _ = writeln!(
                out,
                "--no-merge: the earlier {} copied to {}",
                path.display(),
                bak.display()
            );
        }
        write_calibration(path, &c, &note, &records, &fingerprints)?;
    }
    let _ = writeln!(
        out,
        "fitted: μs coal-coal {:.4}, coal-steel {:.4}, coal-rubber {:.4}, μr {:.4} (s = {:.4}{}) -> {} {:.2} ± {:.2} kN vs site {TARGET_SHEAR_KN} kN ({}); {}",
        c.friction.mu_s_coal_coal,
        c.friction.mu_s_coal_steel,
        c.friction.mu_s_coal_rubber,
        c.friction.mu_r,
        c.scale,
        if c.scale_se.is_finite() {
            format!(" ± {:.4}", c.scale_se)
        } else {
            String::new()
        },
        if c.scale_se.is_finite() {
            "line at s*"
        } else if c.shear_kn.is_finite() {
            "nearest run"
        } else {
            "the calibration file's friction, no run:"
        },
        c.shear_kn,
        c.shear_se_kn,
        if c.within_tolerance {
            "within ± 2 %"
        } else {
            "NOT within ± 2 %"
        },
        if c.slope_kn_per_scale.is_finite() {
            format!("dF/ds (secant) {:.1} kN", c.slope_kn_per_scale)
        } else {
            "no dF/ds (one run: no secant)".into()
        }
    );
    let _ = writeln!(out, "{}", response_text(c.response.as_ref()));
    if let (Some(rho), Some(m)) = (c.particle_density_kg_m3, c.stream_match) {
        let _ = writeln!(out, "fitted: {}", stream_match_text(rho, &m));
    } else if setup.match_stream_density {
        let _ = writeln!(
            out,
            "--match-stream-density: no run recorded its stream density, no ρp fitted"
        );
    }
    if write {
        let _ = writeln!(
            out,
            "wrote {} ({} runs listed, {} pooled: {} earlier + {} new)",
            path.display(),
            records.len(),
            records.iter().filter(|r| r.pooled).count(),
            merged.pooled.len(),
            c.runs.len()
        );
    } else {
        let _ = writeln!(out, "{} left as it is", path.display());
    }
    let js = dir.join("calibration.json");
    std::fs::write(
        &js,
        serde_json::to_string_pretty(&c).map_err(|e| io_err(&js, e))?,
    )
    .map_err(|e| io_err(&js, e))?;
    if skip_capacities {
        if write_surrogate {
            // re-tabulate the surrogate from the last CV014 start-up of `feeder calibrate`
            let sc = Scenario::builtin(feeder_model::scenario::DEFAULT_BUILTIN)?;
            let mut st = DemSettings::from_scenario(&sc)?;
            st.friction = as_stored(&c.friction);
            let csv = dir.join("cv014").join("feeder_dem.csv");
            let rows = super::output::read_csv(&csv)?;
            // the run's own steady time (a prediction runs PREDICTION_STEADY_S, not the
            // scenario's), so the curve's source states what was run
            if let Some(last) = rows.last() {
                st.steady_time_s = (last.s.t_s - st.fill_time_s - st.ramp_time_s).max(0.0);
            }
            let sur = super::surrogate::tabulate(&rows, st.belt_speed_m_s, st.ramp_time_s);
            let steady = std::fs::read(dir.join("cv014").join("summary.json"))
                .ok()
                .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
                .and_then(|v| v["shear_steady_kn"].as_f64())
                .unwrap_or(sur.dynamic_shear_kn);
            let src = surrogate_source(&st, &st.friction, &csv, steady);
            let m = super::scenario_relative(&sc, "load_surrogate.toml");
            super::surrogate::write(&m, &sur, &src)?;
            let _ = writeln!(
                out,
                "wrote {} from {} (steady {:.2} kN, breakaway × {:.3})",
                m.display(),
                csv.display(),
                sur.dynamic_shear_kn,
                sur.breakaway_factor
            );
        }
        return Ok(());
    }
    let _ = writeln!(
        out,
        "\nblind capacity predictions (calibrated friction{}, the particle model of {} carried to every feeder, no re-tuning):",
        match c.particle_density_kg_m3 {
            Some(r) => format!(" and calibrated ρp {r:.1} kg/m³ (stream-matched)"),
            None => String::new(),
        },
        s.file()
    );
    let calibrated = s.dem.clone().unwrap_or_default();
    // at the friction the file ships, so `feeder dem` on a built-in reruns its prediction
    let fr = as_stored(&c.friction);
    let mut table: Vec<CapacityLine> = vec![];
    for b in feeder_model::scenario::BUILTINS {
        let mut sc = Scenario::builtin(b.file)?;
        let (d, carried) = prediction_dem(
            &calibrated,
            &fr,
            c.particle_density_kg_m3,
            &sc.dem.clone().unwrap_or_default(),
        );
        for k in &carried {
            let _ = writeln!(out, "  {}: [dem] {k} (carried)", b.file);
        }
        sc.dem = Some(d);
        let stem = std::path::Path::new(b.file)
            .file_stem()
            .map(|x| x.to_string_lossy().to_string())
            .unwrap_or_default();
        let opts = RunOptions {
            out_dir: dir.join(&stem),
            use_cache: true,
            progress: false,
            write_vtk: false,
            steady_time_s: Some(prediction_steady_s),
        };
        let (r, rows) = run::run_startup_rows(&sc, &opts)?;
        let _ = print_summary(&sc, &r, out);
        if b.file == feeder_model::scenario::DEFAULT_BUILTIN {
            let mut st = DemSettings::from_scenario(&sc)?;
            st.steady_time_s = prediction_steady_s;
            let sur = super::surrogate::tabulate(&rows, st.belt_speed_m_s, st.ramp_time_s);
            let src = surrogate_source(
                &st,
                &fr,
                &opts.out_dir.join("feeder_dem.csv"),
                r.shear_steady_kn,
            );
            let p = dir.join("load_surrogate_dem.toml");
            super::surrogate::write(&p, &sur, &src)?;
            let _ = writeln!(
                out,
                "wrote {} (steady {:.2} kN, breakaway × {:.3})",
                p.display(),
                sur.dynamic_shear_kn,
                sur.breakaway_factor
            );
            if write_surrogate {
                let m = super::scenario_relative(&sc, "load_surrogate.toml");
                super::surrogate::write(&m, &sur, &src)?;
                let _ = writeln!(out, "wrote {}", m.display());
            }
        }
        table.push(CapacityLine {
            name: sc.meta.name.clone(),
            site_tph: sc.outlet.measured_capacity_kg_s.map(|q| q * 3.6),
            plug_tph: sc.seed.capacity_estimate_tph,
            channel_tph: feeder_model::calc::skirt_channel_capacity(&sc.outlet) * 3.6,
            side_m: sc.outlet.side_height_m,
            run: r,
        });
    }
    let _ = writeln!(
        out,
        "\n{:<30} {:>8} {:>10} {:>6} {:>10} {:>10} {:>8} {:>12} {:>8} {:>12} {:>8} {:>10}",
        "case",
        "ρp kg/m³",
        "window s",
        "DEM t/h",
        "± SE",
        "site t/h",
        "diff",
        "plug t/h",
        "diff",
        "channel t/h",
        "diff",
        "bed/side"
    );
    for l in &table {
        let d = |x: Option<f64>, y: Option<f64>| match (x, y) {
            (Some(a), Some(b)) => format!("{:+.1} %", 100.0 * (a - b) / b),
            _ => "-".into(),
        };
        let q = l.run.capacity_tph;
        // the DEM bed past the gate as a share of the side height
        let bed = l.run.gate_stream_steady.bed_height_m / l.side_m;
        let fb = &l.run.capacity_blocks;
        let _ = writeln!(
            out,
            "{:<30} {:>8.1} {:>10} {q:>10.0} {:>6.0} {:>10} {:>8} {:>12} {:>8} {:>12.0} {:>8} {:>10}",
            l.name,
            l.run.coal_density_kg_m3,
            format!(
                "{:.0}–{:.0}{}",
                l.run.steady_window_s.0,
                l.run.steady_window_s.1,
                if fb.steady() { "" } else { " (!)" }
            ),
            fb.se_tph,
            l.site_tph.map(|x| format!("{x:.0}")).unwrap_or("-".into()),
            d(Some(q), l.site_tph),
            l.plug_tph.map(|x| format!("{x:.0}")).unwrap_or("-".into()),
            d(l.plug_tph, l.site_tph),
            l.channel_tph,
            d(Some(l.channel_tph), l.site_tph),
            format!("{:.0} %", 100.0 * bed),
        );
    }
    let _ = writeln!(
        out,
        "DEM t/h: the gate flow over the window (each run: its ramp, then {prediction_steady_s:.0} s steady), ± the SE of its 1-s blocks; (!): the blocks trend at 95 % (not steady)"
    );
    Ok(())
}

#[cfg(test)]
mod tests {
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
        assert_eq!(date_of_unix(0), "1970-01-01");
        assert_eq!(date_of_unix(951_782_400), "2000-02-29");
        assert_eq!(date_of_unix(1_798_761_599), "2026-12-31");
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
        // site's 90.89 kN (the issue's target), and the file's friction is that line's s*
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
}
