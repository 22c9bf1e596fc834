//! Shared plotting pieces of the PNG outputs (`feeder drive`, `feeder startup`): a
//! time-axis chart panel with the project's mesh style, legend entries and dashed site
//! reference lines, so every figure a person reads looks the same.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// A chart with time [s] on x and a physical quantity on y.
pub type TimeChart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Font of axis labels, descriptions and legends.
pub const FONT: (&str, u32) = ("sans-serif", 18);

/// A chart panel on `area`: x from 0 to `t_end_s`, y over `y`, axis descriptions, light grid.
pub fn time_chart<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    t_end_s: f64,
    y: Range<f64>,
    y_desc: &str,
    x_desc: &str,
) -> Result<TimeChart<'a, 'b>, String> {
    let mut c = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_end_s.max(1e-6), y)
        .map_err(|e| e.to_string())?;
    c.configure_mesh()
        .y_desc(y_desc)
        .x_desc(x_desc)
        .label_style(FONT)
        .axis_desc_style(FONT)
        .light_line_style(BLACK.mix(0.04))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(c)
}

/// Legend glyph: a short line in `color`.
pub fn legend_line(color: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 25, y)], color.stroke_width(2))
}

/// A solid line series with a legend entry.
pub fn line(
    c: &mut TimeChart<'_, '_>,
    points: impl IntoIterator<Item = (f64, f64)>,
    color: RGBColor,
    label: impl Into<String>,
) -> Result<(), String> {
    c.draw_series(LineSeries::new(points, color.stroke_width(2)))
        .map_err(|e| e.to_string())?
        .label(label)
        .legend(legend_line(color));
    Ok(())
}

/// A dashed reference segment (a site or seed value) with a legend entry.
pub fn dashed(
    c: &mut TimeChart<'_, '_>,
    from: (f64, f64),
    to: (f64, f64),
    color: RGBColor,
    label: impl Into<String>,
) -> Result<(), String> {
    c.draw_series(DashedLineSeries::new(
        [from, to],
        10,
        6,
        color.stroke_width(2),
    ))
    .map_err(|e| e.to_string())?
    .label(label)
    .legend(legend_line(color));
    Ok(())
}

/// Draws the legend box at `pos`.
pub fn legend<'a, 'b: 'a>(
    c: &mut TimeChart<'a, 'b>,
    pos: SeriesLabelPosition,
) -> Result<(), String> {
    c.configure_series_labels()
        .position(pos)
        .label_font(FONT)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panel_with_lines_and_legend_writes_a_png() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.png");
        {
            let root = BitMapBackend::new(&path, (400, 300)).into_drawing_area();
            root.fill(&WHITE).unwrap();
            let mut c = time_chart(&root, 2.0, 0.0..1.0, "y [-]", "t [s]").unwrap();
            line(&mut c, [(0.0, 0.0), (2.0, 1.0)], BLUE, "ramp").unwrap();
            dashed(&mut c, (0.0, 0.5), (2.0, 0.5), RED, "half").unwrap();
            legend(&mut c, SeriesLabelPosition::UpperLeft).unwrap();
            root.present().unwrap();
        }
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
    }
}
