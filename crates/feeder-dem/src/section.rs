//! Where the stream through the gate comes from: time-averaged maps of bulk density, speed
//! along the belt and mass flux on a plane grid, over the steady window of a start-up run.
//!
//! Three maps are kept (all from particle centres, averaged over every sample in the
//! window):
//! - the **opening**: the cross-section (y, z) of the slab x ∈ [x_gate − 0.3, x_gate], the
//!   material about to pass under the gate;
//! - **past the gate**: the cross-section of the slab x ∈ [x_gate + 0.3, x_gate + 0.8], the
//!   slab the capacity and the bed height are measured on;
//! - the **side view** (x, z) of the band |y| < 0.3 m from 3 m behind the gate to 1.5 m past it.
//!
//! The flux of a cell is Σ m·vx / (n · V_cell) \[kg/(m²·s)\] and the flow through the opening
//! is the sum of flux × cell area, split into height zones (below the unmodified ledge, up to
//! the modified ledge, up to the gate edge) and set beside plug flow ρ·v·area of each zone, so
//! a capacity that falls short says which part of the opening carries too little.

use std::path::Path;

/// Length of the measuring slab past the gate \[m\] (x ∈ [x_gate + 0.3, x_gate + 0.8]).
pub const GATE_SLAB_M: f64 = 0.5;

use serde::Serialize;

use super::{FeederDem, FeederDemError, FeederGeometry, io_err};

/// Depth of the opening slab in front of the gate \[m\].
pub const OPENING_SLAB_M: f64 = 0.3;
/// Half-width of the side-view band \[m\].
pub const SIDE_BAND_HALF_M: f64 = 0.3;
/// Cell size of the maps \[m\].
pub const CELL_M: f64 = 0.1;

/// One time-averaged map on a regular grid of the plane (u, z).
#[derive(Debug, Clone)]
pub struct PlaneMap {
    /// Lower left corner (u0, z0) \[m\].
    pub origin: (f64, f64),
    /// Cell size \[m\].
    pub cell_m: f64,
    /// Cells along u and z.
    pub n: (usize, usize),
    /// Depth of the slab normal to the plane \[m\].
    pub depth_m: f64,
    mass: Vec<f64>,
    mom: Vec<f64>,
    samples: usize,
}

impl PlaneMap {
    /// An empty map covering u ∈ [u0, u1], z ∈ [z0, z1].
    pub fn new(u: (f64, f64), z: (f64, f64), cell_m: f64, depth_m: f64) -> Self {
        let nu = ((u.1 - u.0) / cell_m).ceil().max(1.0) as usize;
        let nz = ((z.1 - z.0) / cell_m).ceil().max(1.0) as usize;
        Self {
            origin: (u.0, z.0),
            cell_m,
            n: (nu, nz),
            depth_m,
            mass: vec![0.0; nu * nz],
            mom: vec![0.0; nu * nz],
            samples: 0,
        }
    }

    /// Upper right corner (u1, z1) of the grid: the origin plus whole cells \[m\].
    pub fn far_corner(&self) -> (f64, f64) {
        (
            self.origin.0 + self.n.0 as f64 * self.cell_m,
            self.origin.1 + self.n.1 as f64 * self.cell_m,
        )
    }

    /// Adds one particle (mass \[kg\], speed along the belt \[m/s\]) at (u, z). Returns
    /// whether (u, z) is a cell of the grid: a point outside it (or not finite) is ignored.
    pub fn add(&mut self, u: f64, z: f64, mass_kg: f64, vx_m_s: f64) -> bool {
        let i = ((u - self.origin.0) / self.cell_m).floor();
        let j = ((z - self.origin.1) / self.cell_m).floor();
        if !(i >= 0.0 && j >= 0.0 && i < self.n.0 as f64 && j < self.n.1 as f64) {
            return false;
        }
        let k = j as usize * self.n.0 + i as usize;
        self.mass[k] += mass_kg;
        self.mom[k] += mass_kg * vx_m_s;
        true
    }

    /// Marks the end of one sample (the maps are means over samples).
    pub fn end_sample(&mut self) {
        self.samples += 1;
    }

    /// Samples averaged.
    pub fn samples(&self) -> usize {
        self.samples
    }

    fn norm(&self) -> f64 {
        self.samples.max(1) as f64 * self.cell_m * self.cell_m * self.depth_m
    }

    /// Centre of cell (i, j) \[m\].
    pub fn centre(&self, i: usize, j: usize) -> (f64, f64) {
        (
            self.origin.0 + (i as f64 + 0.5) * self.cell_m,
            self.origin.1 + (j as f64 + 0.5) * self.cell_m,
        )
    }

    /// Mean bulk density of cell (i, j) \[kg/m³\].
    pub fn density(&self, i: usize, j: usize) -> f64 {
        self.mass[j * self.n.0 + i] / self.norm()
    }

    /// Mean mass flux along the belt of cell (i, j) \[kg/(m²·s)\].
    pub fn flux(&self, i: usize, j: usize) -> f64 {
        self.mom[j * self.n.0 + i] / self.norm()
    }

    /// Mass-weighted mean speed along the belt of cell (i, j) \[m/s\] (0 where empty).
    pub fn speed(&self, i: usize, j: usize) -> f64 {
        let m = self.mass[j * self.n.0 + i];
        if m > 0.0 {
            self.mom[j * self.n.0 + i] / m
        } else {
            0.0
        }
    }

    /// Flow through the cells whose centre height is in [z_lo, z_hi) \[kg/s\].
    pub fn flow_kg_s(&self, z_lo: f64, z_hi: f64) -> f64 {
        let a = self.cell_m * self.cell_m;
        let mut q = 0.0;
        for j in 0..self.n.1 {
            let z = self.centre(0, j).1;
            if z >= z_lo && z < z_hi {
                q += (0..self.n.0).map(|i| self.flux(i, j) * a).sum::<f64>();
            }
        }
        q
    }
}

/// Flow through one height zone of the opening against plug flow through its open area.
#[derive(Debug, Clone, Serialize)]
pub struct Zone {
    /// What the zone is.
    pub name: String,
    /// Heights \[m\].
    pub z_m: (f64, f64),
    /// Open area of the zone at the gate \[m²\].
    pub area_m2: f64,
    /// DEM flow through the zone \[t/h\].
    pub flow_tph: f64,
    /// Plug flow ρ_site·v·area \[t/h\].
    pub plug_tph: f64,
}

/// The maps of a run and the zone split of the opening.
#[derive(Debug, Clone)]
pub struct GateSection {
    /// Cross-section of the slab in front of the gate.
    pub opening: PlaneMap,
    /// Cross-section of the slab past the gate (where the capacity is measured).
    pub past: PlaneMap,
    /// Side view of the centre band.
    pub side: PlaneMap,
    x_gate: f64,
    skirt_half: f64,
    h0: f64,
    h1: f64,
    front_h: f64,
    outlet_half: f64,
    tan_alpha: f64,
    z_slice_top: f64,
}

impl GateSection {
    /// Empty maps for the model's geometry.
    pub fn new(g: &FeederGeometry) -> Self {
        let hmax = g.downstream_skirt_height_m.max(g.front_height_m) + 0.1;
        let b = g.skirt_half_width_m;
        Self {
            opening: PlaneMap::new((-b, b), (0.0, hmax), CELL_M, OPENING_SLAB_M),
            past: PlaneMap::new((-b, b), (0.0, hmax), CELL_M, GATE_SLAB_M),
            side: PlaneMap::new(
                (g.x_front_m - 3.0, g.x_front_m + 1.5),
                (0.0, g.z_wall_top_m),
                CELL_M,
                2.0 * SIDE_BAND_HALF_M,
            ),
            x_gate: g.x_front_m,
            skirt_half: b,
            h0: g.h0_m,
            h1: g.h1_m,
            front_h: g.front_height_m,
            outlet_half: g.outlet_half_width_m,
            tan_alpha: g.tan_alpha,
            z_slice_top: g.z_slice_top_m,
        }
    }

    /// Adds the model's current state as one sample.
    pub fn add_sample(&mut self, m: &FeederDem) {
        let w = &m.world;
        let mass = super::model::sphere_mass_shares(w);
        let xg = self.x_gate;
        for ((p, v), &mi) in w.positions().iter().zip(w.velocities()).zip(&mass) {
            if p.x >= xg - OPENING_SLAB_M && p.x < xg {
                self.opening.add(p.y, p.z, mi, v.x);
            } else if p.x >= xg + 0.3 && p.x < xg + 0.3 + GATE_SLAB_M {
                self.past.add(p.y, p.z, mi, v.x);
            }
            if p.y.abs() < SIDE_BAND_HALF_M {
                self.side.add(p.x, p.z, mi, v.x);
            }
        }
        self.opening.end_sample();
        self.past.end_sample();
        self.side.end_sample();
    }

    /// Half-width of the open gate cross-section at height z \[m\] (the full skirt width below
    /// the modified ledge, the hopper walls above it, closed above the gate edge).
    pub fn open_half_width_m(&self, z: f64) -> f64 {
        if z >= self.front_h {
            0.0
        } else if z < self.h1 {
            self.skirt_half
        } else {
            (self.outlet_half + (z - self.h0).max(0.0) * self.tan_alpha).min(self.skirt_half)
        }
    }

    /// The opening split into height zones, each beside plug flow at `rho_kg_m3` and `v_m_s`.
    pub fn zones(&self, rho_kg_m3: f64, v_m_s: f64) -> Vec<Zone> {
        let mut cuts = vec![(0.0, self.h0.min(self.front_h), "below the unmodified ledge")];
        if self.h1 > self.h0 + 1e-9 {
            cuts.push((
                self.h0,
                self.h1.min(self.front_h),
                "up to the modified ledge",
            ));
        }
        let top = self.h0.max(self.h1);
        if self.front_h > top + 1e-9 {
            cuts.push((top, self.front_h, "ledge to the gate edge"));
        }
        cuts.into_iter()
            .filter(|(a, b, _)| b > a)
            .map(|(a, b, name)| {
                // open area by the midpoint rule on 1 cm strips
                let n = ((b - a) / 0.01).ceil().max(1.0) as usize;
                let dz = (b - a) / n as f64;
                let area: f64 = (0..n)
                    .map(|k| 2.0 * self.open_half_width_m(a + (k as f64 + 0.5) * dz) * dz)
                    .sum();
                Zone {
                    name: name.to_string(),
                    z_m: (a, b),
                    area_m2: area,
                    flow_tph: self.opening.flow_kg_s(a, b) * 3.6,
                    plug_tph: rho_kg_m3 * v_m_s * area * 3.6,
                }
            })
            .collect()
    }

    /// Where the stream past the gate falls short of the skirt channel running full at belt
    /// speed (side height × skirt width × v at `rho_kg_m3`, the site's capacity law within
    /// −1…+4 %, docs/calc.md): the capacity slab's map split by cell into the belt layer (the
    /// lowest cell row), the skirt layers (the outermost cell column each side), the upper and
    /// lower halves of the corners under the hopper side walls (|y| beyond the outlet's
    /// half-width) and the core under the outlet, each beside plug flow through its part of
    /// the channel, and the top cell row, the cells at and above the side height (their plug
    /// area only the channel's part of them, below the side height). The
    /// zones' plug flows add up to the channel-full flow and their flows to the slab's flow.
    /// The layers are one cell (0.1 m, about one particle diameter) thick, and the maps bin
    /// particle centres, which cannot come nearer a wall than their radius: the belt and skirt
    /// layers include that wall void (with the ρp matched to the stream's bulk density, the
    /// core makes it up), while the upper corners, open above past the gate, are not next
    /// to a wall. The top row's ratio is not a density: it counts the centres above the side
    /// height against the few millimetres of channel in the row.
    pub fn stream_zones(&self, rho_kg_m3: f64, v_m_s: f64) -> Vec<Zone> {
        const NAMES: [&str; 6] = [
            "belt layer (lowest 0.1 m)",
            "skirt layers (outermost cell column)",
            "corners under the side walls, upper half",
            "corners under the side walls, lower half",
            "core under the outlet",
            "top cell row, at and above the side height",
        ];
        let map = &self.past;
        let (b, side, c) = (self.skirt_half, self.h1.max(self.h0), map.cell_m);
        let mut area = [0.0; 6];
        let mut flow = [0.0; 6];
        let mut zr = [(f64::INFINITY, f64::NEG_INFINITY); 6];
        for j in 0..map.n.1 {
            for i in 0..map.n.0 {
                let (u, z) = map.centre(i, j);
                let k = if z >= side {
                    5
                } else if j == 0 {
                    0
                } else if u - 0.5 * c < -b + 1e-9 || u + 0.5 * c > b - 1e-9 {
                    1
                } else if u.abs() > self.outlet_half {
                    if z >= 0.5 * side { 2 } else { 3 }
                } else {
                    4
                };
                // the cell's part of the channel |y| < b, z < side (none above it)
                let du = ((u + 0.5 * c).min(b) - (u - 0.5 * c).max(-b)).max(0.0);
                let dz = ((z + 0.5 * c).min(side) - (z - 0.5 * c).max(0.0)).max(0.0);
                area[k] += du * dz;
                flow[k] += map.flux(i, j) * c * c;
                zr[k] = (zr[k].0.min(z - 0.5 * c), zr[k].1.max(z + 0.5 * c));
            }
        }
        (0..6)
            .filter(|&k| zr[k].0.is_finite())
            .map(|k| Zone {
                name: NAMES[k].to_string(),
                z_m: if k == 5 {
                    zr[k]
                } else {
                    (zr[k].0, zr[k].1.min(side))
                },
                area_m2: area[k],
                flow_tph: flow[k] * 3.6,
                plug_tph: rho_kg_m3 * v_m_s * area[k] * 3.6,
            })
            .collect()
    }

    /// Fills the past-the-gate map from the `past_gate` rows of a `gate_section.csv` that
    /// [`GateSection::write_csv`] wrote for the same geometry (one sample: the run's means),
    /// so [`GateSection::stream_zones`] can be taken again from an earlier run's output.
    /// A row that does not parse, or lies outside this geometry's map, is an error naming
    /// the file and the row.
    pub fn read_past_csv(&mut self, path: &Path) -> Result<(), FeederDemError> {
        #[derive(serde::Deserialize)]
        struct Row {
            map: String,
            u_m: f64,
            z_m: f64,
            bulk_density_kg_m3: f64,
            speed_m_s: f64,
        }
        let mut r = csv::Reader::from_path(path).map_err(|e| io_err(path, e))?;
        let map = &mut self.past;
        let v_cell = map.cell_m * map.cell_m * map.depth_m;
        let (u1, z1) = map.far_corner();
        let mut cells = 0;
        for (k, row) in r.deserialize::<Row>().enumerate() {
            let row = row.map_err(|e| io_err(path, format!("row {}: {e}", k + 2)))?;
            if row.map != "past_gate" {
                continue;
            }
            let finite = row.bulk_density_kg_m3.is_finite() && row.speed_m_s.is_finite();
            if !(finite
                && map.add(
                    row.u_m,
                    row.z_m,
                    row.bulk_density_kg_m3 * v_cell,
                    row.speed_m_s,
                ))
            {
                return Err(io_err(
                    path,
                    format!(
                        "row {}: past_gate cell (u {}, z {}) is not a cell of this scenario's map (u {:.3}…{u1:.3}, z {:.3}…{z1:.3} m): the file of another scenario?",
                        k + 2,
                        row.u_m,
                        row.z_m,
                        map.origin.0,
                        map.origin.1
                    ),
                ));
            }
            cells += 1;
        }
        if cells != map.n.0 * map.n.1 {
            return Err(io_err(
                path,
                format!(
                    "{cells} past_gate cells, this scenario's map has {} × {}: the file of another scenario?",
                    map.n.0, map.n.1
                ),
            ));
        }
        map.end_sample();
        Ok(())
    }

    /// Writes the three maps as CSV (map, u_m, z_m, bulk_density_kg_m3, speed_m_s,
    /// mass_flux_kg_m2s; u is y for the cross-sections and x for the side view).
    pub fn write_csv(&self, path: &Path) -> Result<(), FeederDemError> {
        feeder_model::atomic::write_with(path, |tmp| -> csv::Result<()> {
            let mut w = csv::Writer::from_path(tmp)?;
            w.write_record([
                "map",
                "u_m",
                "z_m",
                "bulk_density_kg_m3",
                "speed_m_s",
                "mass_flux_kg_m2s",
            ])?;
            for (name, map) in [
                ("opening", &self.opening),
                ("past_gate", &self.past),
                ("side", &self.side),
            ] {
                for j in 0..map.n.1 {
                    for i in 0..map.n.0 {
                        let (u, z) = map.centre(i, j);
                        w.write_record([
                            name.to_string(),
                            format!("{u:.3}"),
                            format!("{z:.3}"),
                            format!("{:.2}", map.density(i, j)),
                            format!("{:.4}", map.speed(i, j)),
                            format!("{:.2}", map.flux(i, j)),
                        ])?;
                    }
                }
            }
            w.flush()?;
            Ok(())
        })
        .map_err(|e| io_err(path, e))
    }

    /// PNG: the side view (speed along the belt, voids white) above the two cross-sections
    /// (mass flux against plug flow), with the outline of skirts, ledges and gate edge.
    pub fn plot(
        &self,
        path: &Path,
        title: &str,
        rho_kg_m3: f64,
        v_m_s: f64,
    ) -> Result<(), FeederDemError> {
        use plotters::prelude::*;
        feeder_model::atomic::write_with(path, |tmp| -> std::io::Result<()> {
            // inside the write the messages alone; the error names the final path
            let e = |m: String| std::io::Error::other(m);
            let root = BitMapBackend::new(tmp, (1400, 1100)).into_drawing_area();
            root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
            let root = root
                .titled(title, ("sans-serif", 20))
                .map_err(|x| e(x.to_string()))?;
            let (top, bottom) = root.split_vertically(560);
            let (bl, br) = bottom.split_horizontally(700);
            // empty below 15 % of the site bulk density
            let void = 0.15 * rho_kg_m3;
            let plug = rho_kg_m3 * v_m_s;

            // side view: speed along the belt
            let s = &self.side;
            let caption = format!(
                "side view, band |y| < {SIDE_BAND_HALF_M} m: speed along the belt (0 → {v_m_s} m/s), white = void (< {void:.0} kg/m³)"
            );
            let mut c = heat_map(
                &top,
                s,
                &caption,
                "x along the belt [m] (gate at the red line)",
                void,
                &|i, j| s.speed(i, j) / v_m_s,
            )
            .map_err(e)?;
            let (x0, z1) = (s.origin.0, s.far_corner().1);
            let xg = self.x_gate;
            c.draw_series(LineSeries::new(
                [(xg, self.front_h), (xg, z1)],
                RED.stroke_width(3),
            ))
            .map_err(|x| e(x.to_string()))?;
            c.draw_series(LineSeries::new(
                [(x0, self.z_slice_top), (xg, self.z_slice_top)],
                BLACK.stroke_width(1),
            ))
            .map_err(|x| e(x.to_string()))?
            .label("top of the modelled slice (lid at rest)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
            legend(&mut c).map_err(e)?;

            // cross-sections: mass flux against plug flow
            for (area, map, what) in [
                (&bl, &self.opening, "in front of the gate"),
                (&br, &self.past, "past the gate (capacity slab)"),
            ] {
                let caption =
                    format!("{what}: mass flux / plug flow ρ·v = {plug:.0} kg/(m²·s), 0 → 1.2");
                let mut c = heat_map(
                    area,
                    map,
                    &caption,
                    "y across the belt [m]",
                    void,
                    &|i, j| map.flux(i, j) / plug / 1.2,
                )
                .map_err(e)?;
                // outline of the open gate cross-section
                let n = 60;
                let z_at = |k: usize| self.front_h * k as f64 / n as f64;
                let outline: Vec<(f64, f64)> = (0..=n)
                    .map(|k| (-self.open_half_width_m(z_at(k) - 1e-9), z_at(k)))
                    .chain(
                        (0..=n)
                            .rev()
                            .map(|k| (self.open_half_width_m(z_at(k) - 1e-9), z_at(k))),
                    )
                    .collect();
                c.draw_series(LineSeries::new(outline, RED.stroke_width(2)))
                    .map_err(|x| e(x.to_string()))?
                    .label("open cross-section at the gate")
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
                legend(&mut c).map_err(e)?;
            }
            root.present().map_err(|x| e(x.to_string()))
        })
        .map_err(|x| io_err(path, x))
    }
}

type Chart<'a, 'b> = plotters::chart::ChartContext<
    'a,
    plotters::prelude::BitMapBackend<'b>,
    plotters::prelude::Cartesian2d<
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
    >,
>;

/// A chart over the map's extent with its non-void cells coloured by `value(i, j)` in [0, 1]
/// (viridis, clamped).
fn heat_map<'a, 'b>(
    area: &'a plotters::prelude::DrawingArea<
        plotters::prelude::BitMapBackend<'b>,
        plotters::coord::Shift,
    >,
    map: &PlaneMap,
    caption: &str,
    x_desc: &str,
    void_kg_m3: f64,
    value: &dyn Fn(usize, usize) -> f64,
) -> Result<Chart<'a, 'b>, String> {
    use plotters::prelude::*;
    use plotters::style::colors::colormaps::ViridisRGB;
    let (u0, z0) = map.origin;
    let (u1, z1) = map.far_corner();
    let mut c = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 15))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(u0..u1, z0..z1)
        .map_err(|x| x.to_string())?;
    c.configure_mesh()
        .disable_mesh()
        .x_desc(x_desc)
        .y_desc("z [m]")
        .draw()
        .map_err(|x| x.to_string())?;
    let h = 0.5 * map.cell_m;
    let cells = (0..map.n.1).flat_map(|j| (0..map.n.0).map(move |i| (i, j)));
    c.draw_series(
        cells
            .filter(|&(i, j)| map.density(i, j) >= void_kg_m3)
            .map(|(i, j)| {
                let (u, z) = map.centre(i, j);
                let col = ViridisRGB.get_color_normalized(value(i, j).clamp(0.0, 1.0), 0.0, 1.0);
                Rectangle::new([(u - h, z - h), (u + h, z + h)], col.filled())
            }),
    )
    .map_err(|x| x.to_string())?;
    Ok(c)
}

/// The series legend in the upper right corner.
fn legend<'a, 'b: 'a>(c: &mut Chart<'a, 'b>) -> Result<(), String> {
    use plotters::prelude::*;
    c.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|x| x.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generated geometry of models/cv014.toml (CV014 after the alteration).
    fn cv014_geometry() -> FeederGeometry {
        let s = feeder_model::scenario::Scenario::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../models/cv014.toml"
        )))
        .unwrap();
        let settings = crate::DemSettings::from_scenario(&s).unwrap();
        crate::geometry::generate(&settings).unwrap()
    }

    #[test]
    fn zones_cover_the_open_gate_cross_section_of_cv014() {
        // CV014 after the alteration: Bs 1.765 m, ledges 0.615 / 0.805 m, gate edge 0.990 m,
        // outlet 0.890 m, α 30°. Below the modified ledge the opening is the skirt width;
        // above it the hopper walls, half-width wo/2 + (z − h0)·tan α.
        let g = cv014_geometry();
        let sec = GateSection::new(&g);
        let z = sec.zones(860.0, 0.7);
        assert_eq!(z.len(), 3);
        let (bs, h0, h1, fh, ta) = (1.765, 0.615, 0.805, 0.990, 30f64.to_radians().tan());
        assert!((z[0].area_m2 - bs * h0).abs() < 1e-3, "{:?}", z[0]);
        assert!((z[1].area_m2 - bs * (h1 - h0)).abs() < 1e-3, "{:?}", z[1]);
        // ∫ 2·(wo/2 + (z − h0)·tan α) dz from h1 to fh
        let trap = 0.890 * (fh - h1) + ta * ((fh - h0).powi(2) - (h1 - h0).powi(2));
        assert!((z[2].area_m2 - trap).abs() < 1e-3, "{:?} vs {trap}", z[2]);
        let plug: f64 = z.iter().map(|z| z.plug_tph).sum();
        let area = bs * h1 + trap;
        assert!((plug - 860.0 * 0.7 * area * 3.6).abs() < 1.0, "{plug}");
        // no samples yet: no flow
        assert!(z.iter().all(|z| z.flow_tph == 0.0));

        // a plug filling the lowest zone at belt speed carries its plug flow there, nothing above
        let mut sec = sec;
        let m = 860.0 * CELL_M * CELL_M * OPENING_SLAB_M; // one cell's mass at 860 kg/m³
        for _ in 0..4 {
            let mut y = -bs / 2.0 + 0.05;
            while y < bs / 2.0 {
                for j in 0..6 {
                    sec.opening.add(y, 0.05 + 0.1 * j as f64, m, 0.7);
                }
                y += 0.1;
            }
            sec.opening.end_sample();
        }
        let z = sec.zones(860.0, 0.7);
        // the grid covers the skirt width in whole cells: 18 × 0.1 m against Bs 1.765 m
        let covered = 18.0 * 0.1 * 0.6 / (bs * 0.6);
        let share = z[0].flow_tph / z[0].plug_tph;
        assert!((share - covered * 0.6 / h0).abs() < 0.01, "{share}");
        assert_eq!(z[1].flow_tph, 0.0);
        let png = std::env::temp_dir().join(format!("gate_section_{}.png", std::process::id()));
        sec.plot(&png, "test", 860.0, 0.7).unwrap();
        assert!(std::fs::metadata(&png).unwrap().len() > 10_000);
        let _ = std::fs::remove_file(&png);
    }

    #[test]
    fn stream_zones_find_empty_corners_and_add_up_to_the_channel() {
        // CV014 past the gate: a plug at 860 kg/m³ and belt speed filling the skirt channel
        // (Bs 1.765 m × side height 0.805 m) except most of the upper halves of the corners
        // under the side walls (outlet half-width 0.445 m): 0.5 < |y| < 0.78 m, z > 0.41 m
        // is empty (the 0.1 m cells are aligned to the left skirt, so the zones' cells only
        // roughly follow these lines)
        let g = cv014_geometry();
        let mut sec = GateSection::new(&g);
        let (bs, side, rho, v) = (1.765, 0.805, 860.0, 0.7);
        // one particle per strip of the slab (177 × 81 strips over Bs × side) at 860 kg/m³
        let (ny, nz) = (177, 81);
        let (dy, dz) = (bs / ny as f64, side / nz as f64);
        let m = rho * dy * dz * super::GATE_SLAB_M;
        for _ in 0..2 {
            for i in 0..ny {
                let y: f64 = -bs / 2.0 + (i as f64 + 0.5) * dy;
                for j in 0..nz {
                    let z = (j as f64 + 0.5) * dz;
                    if !(y.abs() > 0.5 && y.abs() < 0.78 && z > 0.41) {
                        sec.past.add(y, z, m, v);
                    }
                }
            }
            sec.past.end_sample();
        }
        let zs = sec.stream_zones(rho, v);
        let channel = rho * v * bs * side * 3.6;
        let plug: f64 = zs.iter().map(|z| z.plug_tph).sum();
        assert!(
            (plug - channel).abs() < 1e-6 * channel,
            "{plug} vs {channel}"
        );
        let flow: f64 = zs.iter().map(|z| z.flow_tph).sum();
        let slab = sec.past.flow_kg_s(0.0, 10.0) * 3.6;
        assert!((flow - slab).abs() < 1e-6 * slab, "{flow} vs {slab}");
        let by = |n: &str| zs.iter().find(|z| z.name.starts_with(n)).unwrap();
        // the full zones carry their plug flow (the strips fill the 0.1 m cells to ± 3 %)
        for n in [
            "belt layer",
            "skirt layers",
            "core",
            "corners under the side walls, lower",
        ] {
            let z = by(n);
            assert!((z.flow_tph / z.plug_tph - 1.0).abs() < 0.03, "{z:?}");
        }
        // the upper corners are mostly empty: 0.28 m² of channel (20 %), of which ≈ 25 %
        // (the strips next to the core and the right skirt layer) is still full
        let up = by("corners under the side walls, upper");
        assert!(up.flow_tph < 0.4 * up.plug_tph, "{up:?}");
        assert!((up.area_m2 - 0.28).abs() < 0.01, "{up:?}");
        let short = zs.iter().map(|z| z.plug_tph - z.flow_tph).sum::<f64>();
        assert!(
            (short - (up.plug_tph - up.flow_tph)).abs() < 0.02 * short,
            "{zs:?}"
        );
        // the top cell row holds the channel's last 5 mm (0.800–0.805 m), full here
        let top = by("top cell row");
        assert!((top.area_m2 - bs * 0.005).abs() < 1e-9, "{top:?}");
    }

    #[test]
    fn stream_zones_survive_the_csv_round_trip_and_bad_files_are_errors() {
        crate::test_support::workspace_cwd();
        let g = cv014_geometry();
        let mut sec = GateSection::new(&g);
        // a stream at belt speed 0.5 m deep over the core, 0.3 m deep at the sides
        let m = 860.0 * 0.01 * 0.01 * super::GATE_SLAB_M;
        for i in 0..176 {
            let y = -0.88 + 0.01 * (i as f64 + 0.5);
            let top = if y.abs() < 0.445 { 0.5 } else { 0.3 };
            for j in 0..(top * 100.0) as usize {
                sec.past.add(y, 0.01 * (j as f64 + 0.5), m, 0.7);
            }
        }
        sec.past.end_sample();
        sec.opening.end_sample();
        sec.side.end_sample();
        let dir = std::env::temp_dir().join(format!("stream_zones_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("gate_section.csv");
        sec.write_csv(&csv).unwrap();
        let mut again = GateSection::new(&g);
        again.read_past_csv(&csv).unwrap();
        for (a, b) in sec
            .stream_zones(860.0, 0.7)
            .iter()
            .zip(again.stream_zones(860.0, 0.7))
        {
            assert_eq!(a.name, b.name);
            assert!(
                (a.flow_tph - b.flow_tph).abs() < 1e-3 * a.plug_tph.max(1.0),
                "{a:?} {b:?}"
            );
        }
        // a malformed number names the file and the row
        let text = std::fs::read_to_string(&csv).unwrap();
        let bad = dir.join("bad.csv");
        std::fs::write(&bad, text.replacen("past_gate,-0.832", "past_gate,x", 1)).unwrap();
        let e = GateSection::new(&g)
            .read_past_csv(&bad)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.csv") && e.contains("row "), "{e}");
        // another geometry's map (CV404: 1.95 m skirts) is refused
        let s404 = feeder_model::scenario::Scenario::builtin("models/cv404.toml").unwrap();
        let g404 =
            crate::geometry::generate(&crate::DemSettings::from_scenario(&s404).unwrap()).unwrap();
        let e = GateSection::new(&g404)
            .read_past_csv(&csv)
            .unwrap_err()
            .to_string();
        assert!(e.contains("another scenario"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_uniform_plug_gives_density_times_speed_and_its_flow() {
        // a plug of density ρ moving at v fills u ∈ [0, 1), z ∈ [0, 0.5) of a slab of depth L:
        // one particle of mass m per cell per sample gives ρ = m / (a² L), flux ρ·v, and the
        // flow through z < 0.5 is ρ·v·(1 × 0.5)
        let (cell, depth, m, v) = (0.1, 0.3, 2.58, 0.7);
        let mut map = PlaneMap::new((0.0, 1.0), (0.0, 1.0), cell, depth);
        for _ in 0..3 {
            for i in 0..10 {
                for j in 0..5 {
                    map.add(0.05 + 0.1 * i as f64, 0.05 + 0.1 * j as f64, m, v);
                }
            }
            assert!(!map.add(5.0, 0.5, 100.0, 1.0)); // outside: ignored
            assert!(!map.add(f64::NAN, 0.5, 100.0, 1.0)); // not finite: ignored
            map.end_sample();
        }
        let rho = m / (cell * cell * depth);
        assert!((map.density(3, 2) - rho).abs() < 1e-9 * rho);
        assert!((map.flux(3, 2) - rho * v).abs() < 1e-9 * rho);
        assert!((map.speed(3, 2) - v).abs() < 1e-12);
        assert_eq!(map.density(3, 7), 0.0);
        let q = map.flow_kg_s(0.0, 1.0);
        assert!((q - rho * v * 0.5).abs() < 1e-9 * q, "{q}");
        assert!((map.flow_kg_s(0.5, 1.0)).abs() < 1e-12);
    }
}
