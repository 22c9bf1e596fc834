//! Site recordings (reference-data §7): a CSV with a header row, SI units, one row per sample.
//!
//! `t_s` is required; any of `i_motor_a` (RMS line current), `v_line_v` (RMS line-line
//! voltage), `n_motor_rpm`, `v_belt_mps`, `p_kw`, `f_shear_kn` may follow. Time need not be
//! uniform but must increase strictly. Unknown columns are kept (as text, so no data is
//! lost) and ignored with a warning that [`Recording::warnings`] returns for the caller to
//! print. Lines starting with `#` are comments.
//!
//! The measurement device and the start time offset come from a sidecar TOML beside the
//! CSV (`rec.csv` + `rec.toml`, see [`RecordingMeta`]) or from CLI options that override it.
//!
//! Every error names the file, the 1-based line in the file and the column.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// A known recording channel (reference-data §7), in SI units as named.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Channel {
    /// `i_motor_a`: RMS motor line current, A.
    IMotorA,
    /// `v_line_v`: RMS line-line voltage at the motor terminals, V.
    VLineV,
    /// `n_motor_rpm`: motor shaft speed, rpm.
    NMotorRpm,
    /// `v_belt_mps`: belt speed, m/s.
    VBeltMps,
    /// `p_kw`: electrical input power, kW.
    PKw,
    /// `f_shear_kn`: hopper shear force on the belt, kN.
    FShearKn,
}

impl Channel {
    /// All channels, in the order of reference-data §7.
    pub const ALL: [Channel; 6] = [
        Channel::IMotorA,
        Channel::VLineV,
        Channel::NMotorRpm,
        Channel::VBeltMps,
        Channel::PKw,
        Channel::FShearKn,
    ];

    /// The CSV header name of the channel.
    pub fn column(self) -> &'static str {
        match self {
            Channel::IMotorA => "i_motor_a",
            Channel::VLineV => "v_line_v",
            Channel::NMotorRpm => "n_motor_rpm",
            Channel::VBeltMps => "v_belt_mps",
            Channel::PKw => "p_kw",
            Channel::FShearKn => "f_shear_kn",
        }
    }

    /// The channel with this CSV header name, if it is one of reference-data §7.
    pub fn from_column(name: &str) -> Option<Channel> {
        Channel::ALL.into_iter().find(|c| c.column() == name)
    }
}

impl fmt::Display for Channel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.column())
    }
}

/// How each sample was formed by the instrument.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Averaging {
    /// RMS over the sample's window (a true-RMS clamp meter or power analyser). The default:
    /// reference-data §7 defines `i_motor_a` as an RMS current.
    #[default]
    Rms,
    /// Arithmetic mean over the window (a logger averaging an already-RMS transducer output).
    Mean,
    /// Instantaneous value at the sample instant (of an already-RMS quantity).
    Instant,
}

impl fmt::Display for Averaging {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Averaging::Rms => "rms",
            Averaging::Mean => "mean",
            Averaging::Instant => "instant",
        })
    }
}

/// The load state of the feeder during the recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LoadMode {
    /// Full hopper: hopper shear force acts on the belt.
    Loaded,
    /// Empty belt: conveyor resistances only.
    Empty,
}

impl fmt::Display for LoadMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            LoadMode::Loaded => "loaded",
            LoadMode::Empty => "empty",
        })
    }
}

/// Metadata of a recording: the instrument and what the site knows about the start.
///
/// Read from the sidecar TOML (`rec.toml` beside `rec.csv`), e.g.
/// ```toml
/// device = "Fluke 376 clamp meter"
/// averaging = "rms"      # rms | mean | instant
/// window_s = 0.02        # averaging window of one sample; default: the sample interval
/// switch_on_s = 2.8      # recording time of the switch-on, if known (else estimated)
/// mode = "loaded"        # loaded | empty, if known (else detected from the data)
/// ```
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordingMeta {
    /// Free-text name of the measurement device.
    #[serde(default)]
    pub device: Option<String>,
    /// How a sample is formed (default RMS over its interval).
    #[serde(default)]
    pub averaging: Averaging,
    /// Averaging window of one sample, s. `None`: the interval to the previous sample.
    #[serde(default)]
    pub window_s: Option<f64>,
    /// Start time offset: the recording-clock time of the switch-on, s, if known.
    #[serde(default, alias = "start_offset_s")]
    pub switch_on_s: Option<f64>,
    /// Loaded or empty, if known.
    #[serde(default)]
    pub mode: Option<LoadMode>,
    /// Free-text notes.
    #[serde(default)]
    pub notes: Option<String>,
}

/// An error reading a recording or its sidecar. Lines are 1-based lines of the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The CSV is malformed (e.g. a row with a different number of cells than the header).
    #[error("{path}: line {line}: {message}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line in the file (0 if unknown).
        line: u64,
        /// What the CSV reader said.
        message: String,
    },
    /// The required `t_s` column is missing.
    #[error("{path}: required column `{column}` missing (header has: {header})")]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The missing column.
        column: String,
        /// The header as found.
        header: String,
    },
    /// The same column name appears twice.
    #[error("{path}: column `{column}` appears twice in the header")]
    DuplicateColumn {
        /// The file.
        path: PathBuf,
        /// The repeated column.
        column: String,
    },
    /// A cell of a known column is empty.
    #[error("{path}: line {line}, column `{column}`: empty cell")]
    EmptyCell {
        /// The file.
        path: PathBuf,
        /// 1-based line in the file.
        line: u64,
        /// The column.
        column: String,
    },
    /// A cell of a known column is not a finite number (text, NaN or infinite).
    #[error("{path}: line {line}, column `{column}`: `{text}` is not a finite number")]
    NotANumber {
        /// The file.
        path: PathBuf,
        /// 1-based line in the file.
        line: u64,
        /// The column.
        column: String,
        /// The cell as written.
        text: String,
    },
    /// Time does not increase strictly.
    #[error(
        "{path}: line {line}, column `t_s`: time {t_s} s does not increase (previous sample {prev_s} s)"
    )]
    NonMonotonicTime {
        /// The file.
        path: PathBuf,
        /// 1-based line in the file.
        line: u64,
        /// The offending time, s.
        t_s: f64,
        /// The previous sample's time, s.
        prev_s: f64,
    },
    /// Fewer than two samples.
    #[error("{path}: {rows} data row(s); a recording needs at least 2")]
    TooShort {
        /// The file.
        path: PathBuf,
        /// Number of data rows found.
        rows: usize,
    },
    /// The sidecar TOML is invalid.
    #[error("{path}: {message}")]
    Sidecar {
        /// The sidecar file.
        path: PathBuf,
        /// What is wrong, naming the field.
        message: String,
    },
}

/// A recording read from CSV: time, the known channels present, unknown columns kept as text.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// Where it was read from (for messages).
    pub path: PathBuf,
    /// Sample times on the recorder's clock, s, strictly increasing.
    pub t_s: Vec<f64>,
    /// Known channels present, each as long as `t_s`.
    pub channels: BTreeMap<Channel, Vec<f64>>,
    /// Unknown columns, kept verbatim (name, cells).
    pub extra: Vec<(String, Vec<String>)>,
    /// Warnings for the caller to print (unknown columns, no current column…).
    pub warnings: Vec<String>,
    /// Instrument and start metadata (sidecar and/or CLI).
    pub meta: RecordingMeta,
}

impl Recording {
    /// Read `path` and, if it exists, its sidecar (`path` with extension `.toml`).
    pub fn read(path: &Path) -> Result<Recording, RecordingError> {
        let text = std::fs::read_to_string(path).map_err(|source| RecordingError::Io {
            path: path.to_owned(),
            source,
        })?;
        let mut rec = Recording::parse_csv(path, &text)?;
        let side = path.with_extension("toml");
        if side.is_file() {
            rec.meta = read_sidecar(&side)?;
        }
        rec.check_meta()?;
        Ok(rec)
    }

    /// Parse CSV text; `path` only names the source in messages. Metadata is left default.
    pub fn parse_csv(path: &Path, text: &str) -> Result<Recording, RecordingError> {
        let p = || path.to_owned();
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .flexible(false)
            .from_reader(text.as_bytes());
        let csv_err = |e: csv::Error| RecordingError::Csv {
            path: path.to_owned(),
            line: e.position().map(|p| p.line()).unwrap_or(0),
            message: e.to_string(),
        };
        let header: Vec<String> = rdr
            .headers()
            .map_err(csv_err)?
            .iter()
            .map(str::to_owned)
            .collect();
        for (i, h) in header.iter().enumerate() {
            if header[..i].contains(h) {
                return Err(RecordingError::DuplicateColumn {
                    path: p(),
                    column: h.clone(),
                });
            }
        }
        let Some(t_col) = header.iter().position(|h| h == "t_s") else {
            return Err(RecordingError::MissingColumn {
                path: p(),
                column: "t_s".into(),
                header: header.join(","),
            });
        };
        let mut warnings = Vec::new();
        let mut known: Vec<(usize, Channel)> = Vec::new();
        let mut unknown: Vec<usize> = Vec::new();
        for (i, h) in header.iter().enumerate() {
            if i == t_col {
                continue;
            }
            match Channel::from_column(h) {
                Some(c) => known.push((i, c)),
                None => {
                    warnings.push(format!(
                        "{}: unknown column `{h}` kept and ignored (known: t_s, {})",
                        path.display(),
                        Channel::ALL.map(Channel::column).join(", ")
                    ));
                    unknown.push(i);
                }
            }
        }
        let mut t_s = Vec::new();
        let mut channels: BTreeMap<Channel, Vec<f64>> =
            known.iter().map(|&(_, c)| (c, Vec::new())).collect();
        let mut extra: Vec<(String, Vec<String>)> = unknown
            .iter()
            .map(|&i| (header[i].clone(), Vec::new()))
            .collect();
        for row in rdr.records() {
            let row = row.map_err(csv_err)?;
            let line = row.position().map(|p| p.line()).unwrap_or(0);
            let num = |col: usize| -> Result<f64, RecordingError> {
                let cell = row.get(col).unwrap_or("");
                if cell.is_empty() {
                    return Err(RecordingError::EmptyCell {
                        path: p(),
                        line,
                        column: header[col].clone(),
                    });
                }
                match cell.parse::<f64>() {
                    Ok(v) if v.is_finite() => Ok(v),
                    _ => Err(RecordingError::NotANumber {
                        path: p(),
                        line,
                        column: header[col].clone(),
                        text: cell.to_owned(),
                    }),
                }
            };
            let t = num(t_col)?;
            if let Some(&prev) = t_s.last()
                && t <= prev
            {
                return Err(RecordingError::NonMonotonicTime {
                    path: p(),
                    line,
                    t_s: t,
                    prev_s: prev,
                });
            }
            t_s.push(t);
            for &(i, c) in &known {
                let v = num(i)?;
                channels.get_mut(&c).expect("inserted above").push(v);
            }
            for (k, &i) in unknown.iter().enumerate() {
                extra[k].1.push(row.get(i).unwrap_or("").to_owned());
            }
        }
        if t_s.len() < 2 {
            return Err(RecordingError::TooShort {
                path: p(),
                rows: t_s.len(),
            });
        }
        if !channels.contains_key(&Channel::IMotorA) {
            warnings.push(format!(
                "{}: no `i_motor_a` column: diagnosis compares the motor current and needs it",
                path.display()
            ));
        }
        Ok(Recording {
            path: path.to_owned(),
            t_s,
            channels,
            extra,
            warnings,
            meta: RecordingMeta::default(),
        })
    }

    /// Validate the metadata against the data (window positive, switch-on inside the record).
    pub fn check_meta(&self) -> Result<(), RecordingError> {
        let side = self.path.with_extension("toml");
        if let Some(w) = self.meta.window_s
            && !(w.is_finite() && w > 0.0)
        {
            return Err(RecordingError::Sidecar {
                path: side,
                message: format!("field `window_s`: {w} s must be a positive number"),
            });
        }
        if let Some(s) = self.meta.switch_on_s {
            let (a, b) = (self.t_s[0], *self.t_s.last().expect("len >= 2"));
            if !(s.is_finite() && s >= a - 60.0 && s < b) {
                return Err(RecordingError::Sidecar {
                    path: side,
                    message: format!(
                        "field `switch_on_s`: {s} s is outside the recording ({a} … {b} s)"
                    ),
                });
            }
        }
        Ok(())
    }

    /// The samples of a channel, if present.
    pub fn channel(&self, c: Channel) -> Option<&[f64]> {
        self.channels.get(&c).map(Vec::as_slice)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Always false: a recording has at least two samples.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// Mean sample interval, s.
    pub fn mean_interval_s(&self) -> f64 {
        (self.t_s[self.len() - 1] - self.t_s[0]) / (self.len() - 1) as f64
    }

    /// Write the recording back as CSV (known channels in the order of reference-data §7, then unknown columns).
    pub fn to_csv(&self) -> String {
        let mut out = String::from("t_s");
        for c in self.channels.keys() {
            out.push(',');
            out.push_str(c.column());
        }
        for (name, _) in &self.extra {
            out.push(',');
            out.push_str(name);
        }
        out.push('\n');
        for k in 0..self.len() {
            out.push_str(&format!("{}", self.t_s[k]));
            for v in self.channels.values() {
                out.push_str(&format!(",{}", v[k]));
            }
            for (_, cells) in &self.extra {
                out.push(',');
                out.push_str(&cells[k]);
            }
            out.push('\n');
        }
        out
    }
}

/// Read a sidecar TOML into [`RecordingMeta`]; errors name the file and field.
pub fn read_sidecar(path: &Path) -> Result<RecordingMeta, RecordingError> {
    let text = std::fs::read_to_string(path).map_err(|source| RecordingError::Io {
        path: path.to_owned(),
        source,
    })?;
    toml::from_str(&text).map_err(|e| RecordingError::Sidecar {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

/// Serialize metadata as sidecar TOML text.
pub fn sidecar_toml(meta: &RecordingMeta) -> String {
    toml::to_string(meta).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Recording, RecordingError> {
        Recording::parse_csv(Path::new("rec.csv"), text)
    }

    #[test]
    fn reads_known_and_keeps_unknown_columns() {
        let r = parse("t_s,i_motor_a,temp_c\n0,1.5,20\n0.02,2.5,21\n").unwrap();
        assert_eq!(r.t_s, vec![0.0, 0.02]);
        assert_eq!(r.channel(Channel::IMotorA).unwrap(), &[1.5, 2.5]);
        assert_eq!(
            r.extra,
            vec![("temp_c".into(), vec!["20".into(), "21".into()])]
        );
        assert_eq!(r.warnings.len(), 1);
        assert!(r.warnings[0].contains("temp_c"), "{:?}", r.warnings);
        assert!((r.mean_interval_s() - 0.02).abs() < 1e-12);
    }

    #[test]
    fn comments_and_whitespace_are_allowed() {
        let r = parse("# clamp meter\nt_s, i_motor_a\n0, 1\n1, 2\n").unwrap();
        assert_eq!(r.channel(Channel::IMotorA).unwrap(), &[1.0, 2.0]);
        assert!(r.warnings.is_empty());
    }

    #[test]
    fn missing_time_column_is_an_error() {
        let e = parse("time,i_motor_a\n0,1\n1,2\n").unwrap_err();
        assert!(matches!(&e, RecordingError::MissingColumn { column, .. } if column == "t_s"));
        assert!(e.to_string().contains("t_s"));
    }

    #[test]
    fn non_monotonic_time_names_line() {
        let e = parse("t_s,i_motor_a\n0,1\n1,2\n1,3\n").unwrap_err();
        match e {
            RecordingError::NonMonotonicTime { line, .. } => assert_eq!(line, 4),
            e => panic!("{e}"),
        }
    }

    #[test]
    fn nan_cell_names_line_and_column() {
        let e = parse("t_s,i_motor_a\n0,1\n1,NaN\n").unwrap_err();
        match &e {
            RecordingError::NotANumber { line, column, .. } => {
                assert_eq!(*line, 3);
                assert_eq!(column, "i_motor_a");
            }
            e => panic!("{e}"),
        }
        assert!(e.to_string().contains("line 3"));
    }

    #[test]
    fn text_cell_is_an_error() {
        let e = parse("t_s,v_line_v\n0,525\n1,abc\n").unwrap_err();
        assert!(
            matches!(&e, RecordingError::NotANumber { line: 3, column, text, .. } if column == "v_line_v" && text == "abc")
        );
    }

    #[test]
    fn empty_cell_names_line_and_column() {
        let e = parse("t_s,i_motor_a,p_kw\n0,1,2\n1,,3\n").unwrap_err();
        assert!(
            matches!(&e, RecordingError::EmptyCell { line: 3, column, .. } if column == "i_motor_a"),
            "{e}"
        );
    }

    #[test]
    fn ragged_row_is_an_error_with_line() {
        let e = parse("t_s,i_motor_a\n0,1\n1,2,3\n").unwrap_err();
        assert!(matches!(e, RecordingError::Csv { line: 3, .. }), "{e}");
    }

    #[test]
    fn too_short_and_duplicate() {
        assert!(matches!(
            parse("t_s,i_motor_a\n0,1\n").unwrap_err(),
            RecordingError::TooShort { rows: 1, .. }
        ));
        assert!(matches!(
            parse("t_s,i_motor_a,i_motor_a\n0,1,1\n1,1,1\n").unwrap_err(),
            RecordingError::DuplicateColumn { .. }
        ));
    }

    #[test]
    fn sidecar_round_trip_and_bad_field() {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("rec.csv");
        std::fs::write(&csv, "t_s,i_motor_a\n0,1\n1,2\n2,3\n").unwrap();
        std::fs::write(
            dir.path().join("rec.toml"),
            "device = \"clamp\"\naveraging = \"mean\"\nwindow_s = 0.1\nstart_offset_s = 0.5\n",
        )
        .unwrap();
        let r = Recording::read(&csv).unwrap();
        assert_eq!(r.meta.averaging, Averaging::Mean);
        assert_eq!(r.meta.switch_on_s, Some(0.5));
        assert_eq!(r.meta.window_s, Some(0.1));
        std::fs::write(dir.path().join("rec.toml"), "averaging = \"peak\"\n").unwrap();
        let e = Recording::read(&csv).unwrap_err();
        assert!(e.to_string().contains("averaging"), "{e}");
        std::fs::write(dir.path().join("rec.toml"), "window_s = -1\n").unwrap();
        let e = Recording::read(&csv).unwrap_err();
        assert!(e.to_string().contains("window_s"), "{e}");
        std::fs::write(dir.path().join("rec.toml"), "colour = 1\n").unwrap();
        assert!(Recording::read(&csv).is_err());
    }

    #[test]
    fn csv_round_trip() {
        let r = parse("t_s,i_motor_a,x\n0,1.5,a\n0.5,2,b\n").unwrap();
        let back = parse(&r.to_csv()).unwrap();
        assert_eq!(r.t_s, back.t_s);
        assert_eq!(r.channels, back.channels);
        assert_eq!(r.extra, back.extra);
    }
}
