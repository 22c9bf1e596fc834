//! Plain-text comparison tables: `quantity | unit | ours | seed | diff % | note`.
//!
//! Every figure we print that the case study also gives is shown beside the seed's value and
//! the difference (team rule). Subcommands build a [`Table`] of [`Section`]s of [`Row`]s and
//! print it with `{}`.
//!
//! ```
//! use feeder_model::report::{Row, Section, Table};
//! let mut t = Table::new("Feeder loads");
//! let mut s = Section::new("Method 1");
//! s.push(Row::new("shear", "kN", 94.311).seed(Some(94.31)).note("Hh capped at 3·Bs"));
//! t.push(s);
//! let text = t.to_string();
//! assert!(text.contains("94.31"));
//! ```

use std::fmt;

/// Relative difference of `value` from `seed` in percent, `None` if the seed is missing or 0.
pub fn diff_percent(value: f64, seed: Option<f64>) -> Option<f64> {
    match seed {
        Some(s) if s != 0.0 && s.is_finite() && value.is_finite() => {
            Some((value - s) / s.abs() * 100.0)
        }
        _ => None,
    }
}

/// Default number of decimals: about five significant digits, at most four decimals.
fn auto_decimals(x: f64) -> usize {
    if x == 0.0 || !x.is_finite() {
        return 2;
    }
    let mag = x.abs().log10().floor() as i32;
    (4 - mag).clamp(0, 4) as usize
}

/// One quantity.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Quantity name.
    pub name: String,
    /// Unit as printed ("kN", "kPa", "" for none).
    pub unit: String,
    /// Our value (in `unit`).
    pub value: f64,
    /// The case study's value (in `unit`), if it gives one.
    pub seed: Option<f64>,
    /// Free text: formula, source, assumption.
    pub note: Option<String>,
    /// Decimals to print (default: about five significant digits).
    pub decimals: Option<usize>,
}

impl Row {
    /// A row without seed value or note.
    pub fn new(name: impl Into<String>, unit: impl Into<String>, value: f64) -> Row {
        Row {
            name: name.into(),
            unit: unit.into(),
            value,
            seed: None,
            note: None,
            decimals: None,
        }
    }

    /// Set the seed value.
    pub fn seed(mut self, seed: Option<f64>) -> Row {
        self.seed = seed;
        self
    }

    /// Set the note.
    pub fn note(mut self, note: impl Into<String>) -> Row {
        self.note = Some(note.into());
        self
    }

    /// Set the number of decimals.
    pub fn decimals(mut self, decimals: usize) -> Row {
        self.decimals = Some(decimals);
        self
    }

    /// (value − seed)/seed in percent.
    pub fn diff_percent(&self) -> Option<f64> {
        diff_percent(self.value, self.seed)
    }

    fn fmt_num(&self, x: f64) -> String {
        let d = self.decimals.unwrap_or_else(|| auto_decimals(x));
        format!("{x:.d$}")
    }
}

/// A titled group of rows with notes printed under it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Section {
    /// Heading.
    pub title: String,
    /// Rows.
    pub rows: Vec<Row>,
    /// Notes printed after the rows (assumptions, corrections, warnings).
    pub notes: Vec<String>,
}

impl Section {
    /// An empty section.
    pub fn new(title: impl Into<String>) -> Section {
        Section {
            title: title.into(),
            ..Section::default()
        }
    }

    /// Append a row.
    pub fn push(&mut self, row: Row) {
        self.rows.push(row);
    }

    /// Append a note.
    pub fn note(&mut self, note: impl Into<String>) {
        self.notes.push(note.into());
    }
}

/// A table of sections with a common column layout.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    /// Title line.
    pub title: String,
    /// Lines printed under the title.
    pub header: Vec<String>,
    /// Sections.
    pub sections: Vec<Section>,
}

impl Table {
    /// An empty table.
    pub fn new(title: impl Into<String>) -> Table {
        Table {
            title: title.into(),
            ..Table::default()
        }
    }

    /// Append a section.
    pub fn push(&mut self, section: Section) {
        self.sections.push(section);
    }

    /// All rows, for look-ups in tests and by other tools.
    pub fn rows(&self) -> impl Iterator<Item = &Row> {
        self.sections.iter().flat_map(|s| s.rows.iter())
    }
}

/// Wrap `text` at `width` columns, continuation lines indented by `indent`.
fn wrap(text: &str, width: usize, first: &str, indent: &str) -> String {
    let mut out = String::new();
    let mut line = first.to_string();
    let mut empty = true;
    for word in text.split_whitespace() {
        if !empty && line.chars().count() + 1 + word.chars().count() > width {
            out.push_str(line.trim_end());
            out.push('\n');
            line = indent.to_string();
            empty = true;
        }
        if !empty {
            line.push(' ');
        }
        line.push_str(word);
        empty = false;
    }
    out.push_str(line.trim_end());
    out.push('\n');
    out
}

impl fmt::Display for Table {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const NOTE_WIDTH: usize = 110;
        let cells: Vec<Vec<[String; 5]>> = self
            .sections
            .iter()
            .map(|s| {
                s.rows
                    .iter()
                    .map(|r| {
                        [
                            r.name.clone(),
                            r.unit.clone(),
                            r.fmt_num(r.value),
                            r.seed.map(|x| r.fmt_num(x)).unwrap_or_default(),
                            r.diff_percent()
                                .map(|d| format!("{d:+.2}"))
                                .unwrap_or_default(),
                        ]
                    })
                    .collect()
            })
            .collect();
        let heads = ["quantity", "unit", "ours", "seed", "diff %"];
        let mut w = heads.map(|h| h.chars().count());
        for row in cells.iter().flatten() {
            for (i, c) in row.iter().enumerate() {
                w[i] = w[i].max(c.chars().count());
            }
        }
        let pad = |s: &str, n: usize, right: bool| {
            let len = s.chars().count();
            let fill = " ".repeat(n.saturating_sub(len));
            if right {
                format!("{fill}{s}")
            } else {
                format!("{s}{fill}")
            }
        };
        let line = |c: &[String; 5]| {
            format!(
                "  {}  {}  {}  {}  {}",
                pad(&c[0], w[0], false),
                pad(&c[1], w[1], false),
                pad(&c[2], w[2], true),
                pad(&c[3], w[3], true),
                pad(&c[4], w[4], true)
            )
        };
        writeln!(f, "{}", self.title)?;
        for h in &self.header {
            write!(f, "{}", wrap(h, NOTE_WIDTH, "", "  "))?;
        }
        let head = heads.map(String::from);
        let head_line = format!("{}  note", line(&head));
        for (s, rows) in self.sections.iter().zip(&cells) {
            writeln!(f)?;
            writeln!(f, "{}", s.title)?;
            if !rows.is_empty() {
                writeln!(f, "{head_line}")?;
            }
            for (r, c) in s.rows.iter().zip(rows) {
                let base = line(c);
                match &r.note {
                    Some(n) => {
                        let first = format!("{base}  ");
                        let indent = " ".repeat(first.chars().count());
                        let width = (first.chars().count() + 60).max(NOTE_WIDTH);
                        write!(f, "{}", wrap(n, width, &first, &indent))?
                    }
                    None => writeln!(f, "{}", base.trim_end())?,
                }
            }
            for n in &s.notes {
                write!(f, "{}", wrap(n, NOTE_WIDTH, "  * ", "    "))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diff_is_relative_to_the_seed() {
        let d = diff_percent(110.0, Some(100.0)).unwrap();
        assert!((d - 10.0).abs() < 1e-12);
        assert_eq!(diff_percent(1.0, None), None);
        assert_eq!(diff_percent(1.0, Some(0.0)), None);
    }

    #[test]
    fn rendering_shows_values_seed_and_diff() {
        let mut t = Table::new("T");
        let mut s = Section::new("S");
        s.push(Row::new("a", "kN", 81.256).seed(Some(81.24)).decimals(2));
        s.push(Row::new("b", "", 1.216_21).note("a note"));
        s.note("section note");
        t.push(s);
        let out = t.to_string();
        assert!(out.contains("81.26"), "{out}");
        assert!(out.contains("81.24"), "{out}");
        assert!(out.contains("+0.02"), "{out}");
        assert!(out.contains("1.2162"), "{out}");
        assert!(out.contains("a note"), "{out}");
        assert!(out.contains("* section note"), "{out}");
    }

    #[test]
    fn wrap_breaks_long_notes() {
        let text = "word ".repeat(50);
        let out = wrap(&text, 40, "", "  ");
        assert!(out.lines().all(|l| l.chars().count() <= 40));
        assert_eq!(out.split_whitespace().count(), 50);
    }
}
