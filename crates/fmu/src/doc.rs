//! What an FMU carries about itself besides `modelDescription.xml`: `documentation/index.html`
//! (what the model is, its variables with units and ranges, its assumptions and the reference
//! data it was checked against) and an icon (`model.png` in FMI 2.0,
//! `terminalsAndIcons/icon.png` in FMI 3.0).

use std::fmt::Write as _;

use crate::model::CoSimModel;
use crate::units;
use crate::variable::{Access, Causality};
use crate::xml::escape;

/// `documentation/index.html` of model `M` in the archive of FMI version `fmi` ("2.0", "3.0").
pub fn index_html<M: CoSimModel>(fmi: &str) -> String {
    let info = M::INFO;
    let vars = M::variables();
    let mut o = String::new();
    let id = escape(info.model_identifier);
    let _ = writeln!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{id}</title>\n\
         <style>body{{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}}\
         table{{border-collapse:collapse;font-size:90%}}td,th{{border:1px solid #bbb;padding:2px 6px;\
         text-align:left;vertical-align:top}}th{{background:#eee}}</style>\n</head>\n<body>"
    );
    let _ = writeln!(o, "<h1>{id}</h1>");
    let _ = writeln!(
        o,
        "<p>{}</p>\n<p>FMI {fmi} Co-Simulation, x86_64 Linux. Default experiment: 0 to {} s, \
         communication step {} s; steps longer than {} s are refused.</p>",
        escape(info.description),
        info.default_stop_time_s,
        info.default_step_s,
        info.max_step_s
    );
    o.push_str(info.notes);
    o.push('\n');
    for (title, causalities) in [
        ("Inputs", &[Causality::Input][..]),
        ("Outputs", &[Causality::Output]),
        (
            "Parameters",
            &[Causality::Parameter, Causality::CalculatedParameter],
        ),
        ("Other variables", &[Causality::Local]),
    ] {
        let rows: Vec<_> = vars
            .iter()
            .filter(|v| causalities.contains(&v.causality))
            .collect();
        if rows.is_empty() {
            continue;
        }
        let _ = writeln!(
            o,
            "<h2>{title}</h2>\n<table>\n<tr><th>name</th><th>unit</th><th>start</th>\
             <th>range</th><th>description</th></tr>"
        );
        for v in rows {
            let (unit, start, range) = match &v.access {
                Access::Real {
                    unit,
                    start,
                    min,
                    max,
                    ..
                } => {
                    let shown = match units::display_unit(unit) {
                        Some(d) => format!("{unit} (shown in {d})"),
                        None => unit.to_string(),
                    };
                    (shown, start.map(|s| format!("{s}")), range(*min, *max))
                }
                Access::Integer {
                    start, min, max, ..
                } => (
                    String::new(),
                    start.map(|s| s.to_string()),
                    range(min.map(f64::from), max.map(f64::from)),
                ),
                Access::Boolean { start, .. } => {
                    (String::new(), start.map(|s| s.to_string()), String::new())
                }
            };
            let _ = writeln!(
                o,
                "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                escape(v.name),
                escape(&unit),
                escape(&start.unwrap_or_default()),
                escape(&range),
                escape(&v.description)
            );
        }
        o.push_str("</table>\n");
    }
    let _ = writeln!(
        o,
        "<p><small>Written by feeder fmu {} from the variable table the binary dispatches \
         on.</small></p>\n</body>\n</html>",
        env!("CARGO_PKG_VERSION")
    );
    o
}

fn range(min: Option<f64>, max: Option<f64>) -> String {
    match (min, max) {
        (Some(a), Some(b)) => format!("{a} … {b}"),
        (Some(a), None) => format!("≥ {a}"),
        (None, Some(b)) => format!("≤ {b}"),
        (None, None) => String::new(),
    }
}

/// The FMU icon, 128 × 128 RGBA PNG: a drive pulley under a belt carrying a heap, white on
/// the accent colour of model `accent` (0xRRGGBB).
pub fn icon_png(accent: u32) -> Vec<u8> {
    const N: usize = 128;
    let bg = [(accent >> 16) as u8, (accent >> 8) as u8, accent as u8, 255];
    let fg = [255u8, 255, 255, 255];
    let mut px = vec![0u8; N * N * 4];
    let inside_rounded = |x: f64, y: f64| {
        let r = 18.0;
        let c = |v: f64| v.clamp(r, N as f64 - r);
        (x - c(x)).hypot(y - c(y)) <= r
    };
    for j in 0..N {
        for i in 0..N {
            let (x, y) = (i as f64 + 0.5, j as f64 + 0.5);
            let mut c = if inside_rounded(x, y) { bg } else { [0; 4] };
            // pulley: a ring and hub at (44, 84)
            let d = (x - 44.0).hypot(y - 84.0);
            let pulley = (16.0..22.0).contains(&d) || d < 5.0;
            // belt: the top strand from the pulley to the tail
            let belt = (60.0..66.0).contains(&y) && (44.0..112.0).contains(&x);
            // heap on the belt
            let heap = y < 60.0 && y > 60.0 - 0.5 * (34.0 - (x - 82.0).abs()).max(0.0) * 1.4;
            if c[3] > 0 && (pulley || belt || heap) {
                c = fg;
            }
            px[(j * N + i) * 4..(j * N + i) * 4 + 4].copy_from_slice(&c);
        }
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, N as u32, N as u32);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        // writing to a Vec cannot fail
        if let Ok(mut w) = enc.write_header() {
            let _ = w.write_image_data(&px);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::{DriveModel, LoadSurrogate};

    #[test]
    fn every_variable_is_documented_with_its_unit() {
        let html = index_html::<DriveModel>("2.0");
        for v in DriveModel::variables() {
            assert!(
                html.contains(&format!("<code>{}</code>", escape(v.name))),
                "{}",
                v.name
            );
            assert!(
                !v.description.trim().is_empty(),
                "{} has no description",
                v.name
            );
        }
        assert!(html.contains("shown in kN"));
        let html = index_html::<LoadSurrogate>("3.0");
        assert!(html.contains("FMI 3.0"));
        assert!(!LoadSurrogate::INFO.notes.is_empty());
    }

    #[test]
    fn the_icon_is_a_readable_png() {
        let png = icon_png(0x1f4e79);
        let dec = png::Decoder::new(std::io::Cursor::new(&png));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size()];
        let frame = r.next_frame(&mut buf).unwrap();
        assert_eq!((frame.width, frame.height), (128, 128));
        // both colours are there: background and the white drawing
        let px: Vec<&[u8]> = buf.chunks(4).collect();
        assert!(px.iter().any(|p| p == &[0x1f, 0x4e, 0x79, 255]));
        assert!(px.iter().any(|p| p == &[255, 255, 255, 255]));
    }
}
