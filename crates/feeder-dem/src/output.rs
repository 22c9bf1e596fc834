//! Files of the feeder DEM run: geometry as STL and legacy VTK (ParaView), particle VTK
//! snapshots, the sample CSV and the PNG plot of shear force and mass flow.

use std::fmt::Write as _;
use std::path::Path;

use dem::{TriMesh, World};

use super::geometry::FeederGeometry;
use super::model::Sample;
use super::{FeederDemError, io_err};

/// Legacy ASCII VTK polydata of a triangle mesh.
pub fn mesh_vtk(mesh: &TriMesh, title: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# vtk DataFile Version 3.0\n{title}\nASCII\nDATASET POLYDATA"
    );
    let _ = writeln!(s, "POINTS {} double", mesh.vertices.len());
    for v in &mesh.vertices {
        let _ = writeln!(s, "{} {} {}", v.x, v.y, v.z);
    }
    let _ = writeln!(
        s,
        "POLYGONS {} {}",
        mesh.triangles.len(),
        4 * mesh.triangles.len()
    );
    for t in &mesh.triangles {
        let _ = writeln!(s, "3 {} {} {}", t[0], t[1], t[2]);
    }
    s
}

/// Writes every part of the geometry as `DIR/<part>.stl` and `DIR/<part>.vtk`; returns the
/// paths written.
pub fn write_geometry(
    g: &FeederGeometry,
    dir: &Path,
) -> Result<Vec<std::path::PathBuf>, FeederDemError> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let mut out = vec![];
    for (part, mesh) in &g.meshes {
        let stl = dir.join(format!("{}.stl", part.name()));
        feeder_model::atomic::write(&stl, mesh.to_stl_binary()).map_err(|e| io_err(&stl, e))?;
        let vtk = dir.join(format!("{}.vtk", part.name()));
        feeder_model::atomic::write(&vtk, mesh_vtk(mesh, part.name()))
            .map_err(|e| io_err(&vtk, e))?;
        out.push(stl);
        out.push(vtk);
    }
    Ok(out)
}

/// Legacy ASCII VTK of the particles (points with radius, velocity, contact force, id).
pub fn particles_vtk(w: &World) -> String {
    let x = w.positions();
    let n = x.len();
    let mut s = String::with_capacity(n * 120);
    let _ = writeln!(
        s,
        "# vtk DataFile Version 3.0\nfeeder DEM particles t = {:.4} s\nASCII\nDATASET POLYDATA",
        w.time_s()
    );
    let _ = writeln!(s, "POINTS {n} double");
    for p in x {
        let _ = writeln!(s, "{:.5} {:.5} {:.5}", p.x, p.y, p.z);
    }
    let _ = writeln!(s, "VERTICES {n} {}", 2 * n);
    for i in 0..n {
        let _ = writeln!(s, "1 {i}");
    }
    let _ = writeln!(
        s,
        "POINT_DATA {n}\nSCALARS radius double 1\nLOOKUP_TABLE default"
    );
    for r in w.radii() {
        let _ = writeln!(s, "{r:.5}");
    }
    let _ = writeln!(s, "SCALARS id double 1\nLOOKUP_TABLE default");
    for id in w.ids() {
        let _ = writeln!(s, "{id}");
    }
    let _ = writeln!(s, "VECTORS velocity double");
    for v in w.velocities() {
        let _ = writeln!(s, "{:.5} {:.5} {:.5}", v.x, v.y, v.z);
    }
    let _ = writeln!(s, "VECTORS force double");
    for f in w.forces() {
        let _ = writeln!(s, "{:.4} {:.4} {:.4}", f.x, f.y, f.z);
    }
    s
}

/// CSV header of [`Sample`] rows (SI units in the names; `stage` is fill / ramp / steady).
pub const CSV_HEADER: [&str; 24] = [
    "t_s",
    "stage",
    "v_belt_mps",
    "f_shear_kn",
    "fx_skirts_kn",
    "fx_hopper_kn",
    "fx_gate_kn",
    "fz_belt_kn",
    "p_belt_kw",
    "lid_pressure_kpa",
    "lid_target_kpa",
    "lid_min_z_m",
    "discharged_t",
    "mass_flow_gate_tph",
    "mass_flow_discharge_tph",
    "bed_height_m",
    "particles",
    "w_downstream_kn",
    "w_below_outlet_kn",
    "outlet_load_kn",
    "lid_gain",
    "gate_speed_mps",
    "gate_bulk_density_kg_m3",
    "resupplied_t",
];

/// A sample with its stage and mass flows, as written to the CSV.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Row {
    /// The averaged sample.
    pub s: Sample,
    /// Stage name.
    pub stage: &'static str,
    /// Mass flow through the gate (Σ m·vx / Δx in a slab past the gate) \[t/h\].
    pub gate_flow_tph: f64,
    /// Mass flow into the discharge region (1 s window) \[t/h\].
    pub discharge_flow_tph: f64,
    /// Mass-weighted mean speed of the stream past the gate \[m/s\] (see
    /// [`super::run::GateStream`]).
    pub gate_speed_m_s: f64,
    /// Bulk density of the stream past the gate \[kg/m³\].
    pub gate_density_kg_m3: f64,
}

/// Writes the rows as CSV.
pub fn write_csv(path: &Path, rows: &[Row]) -> Result<(), FeederDemError> {
    feeder_model::atomic::write_with(path, |tmp| -> csv::Result<()> {
        let mut w = csv::Writer::from_path(tmp)?;
        w.write_record(CSV_HEADER)?;
        for r in rows {
            let s = &r.s;
            let rec = [
                format!("{:.4}", s.t_s),
                r.stage.to_string(),
                format!("{:.4}", s.belt_speed_m_s),
                format!("{:.4}", s.shear_belt_n / 1e3),
                format!("{:.4}", s.fx_skirts_n / 1e3),
                format!("{:.4}", s.fx_hopper_n / 1e3),
                format!("{:.4}", s.fx_gate_n / 1e3),
                format!("{:.4}", s.fz_belt_n / 1e3),
                format!("{:.4}", s.belt_power_w / 1e3),
                format!("{:.4}", s.lid_pressure_pa / 1e3),
                format!("{:.4}", s.lid_target_pa / 1e3),
                format!("{:.4}", s.lid_min_z_m),
                format!("{:.5}", s.discharged_kg / 1e3),
                format!("{:.2}", r.gate_flow_tph),
                format!("{:.2}", r.discharge_flow_tph),
                format!("{:.4}", s.bed_height_m),
                s.particles.to_string(),
                format!("{:.4}", s.w_downstream_n / 1e3),
                format!("{:.4}", s.w_below_outlet_n / 1e3),
                format!("{:.4}", s.outlet_load_n / 1e3),
                format!("{:.4}", s.lid_gain),
                format!("{:.4}", r.gate_speed_m_s),
                format!("{:.1}", r.gate_density_kg_m3),
                format!("{:.5}", s.resupplied_kg / 1e3),
            ];
            w.write_record(&rec)?;
        }
        w.flush()?;
        Ok(())
    })
    .map_err(|e| io_err(path, e))
}

/// Reads a CSV written by [`write_csv`] back into rows (the columns the surrogate and the
/// window means use; unknown stages become "steady").
pub fn read_csv(path: &Path) -> Result<Vec<Row>, FeederDemError> {
    let mut r = csv::Reader::from_path(path).map_err(|e| io_err(path, e))?;
    let h = r.headers().map_err(|e| io_err(path, e))?.clone();
    let col = |name: &str| {
        h.iter()
            .position(|x| x == name)
            .ok_or_else(|| io_err(path, format!("no column {name}")))
    };
    let (ct, cs, cv, cf, cz) = (
        col("t_s")?,
        col("stage")?,
        col("v_belt_mps")?,
        col("f_shear_kn")?,
        col("fz_belt_kn")?,
    );
    let mut out = vec![];
    for (k, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| io_err(path, e))?;
        let num = |c: usize| -> Result<f64, FeederDemError> {
            rec.get(c)
                .and_then(|x| x.parse::<f64>().ok())
                .ok_or_else(|| io_err(path, format!("row {}: column {c} is not a number", k + 2)))
        };
        let stage = match rec.get(cs).unwrap_or("") {
            "fill" => "fill",
            "ramp" => "ramp",
            _ => "steady",
        };
        out.push(Row {
            s: Sample {
                t_s: num(ct)?,
                belt_speed_m_s: num(cv)?,
                shear_belt_n: num(cf)? * 1e3,
                fz_belt_n: num(cz)? * 1e3,
                ..Default::default()
            },
            stage,
            gate_flow_tph: 0.0,
            discharge_flow_tph: 0.0,
            gate_speed_m_s: 0.0,
            gate_density_kg_m3: 0.0,
        });
    }
    Ok(out)
}

/// PNG: shear force on the belt against time (site 90.89 kN marked, like the seed's Fig 29)
/// and the mass flow (site capacity marked).
pub fn plot(
    path: &Path,
    rows: &[Row],
    title: &str,
    site_shear_kn: Option<f64>,
    site_capacity_tph: Option<f64>,
) -> Result<(), FeederDemError> {
    use plotters::prelude::*;
    let t1 = rows.last().map(|r| r.s.t_s).unwrap_or(1.0).max(1e-3);
    feeder_model::atomic::write_with(path, |tmp| -> std::io::Result<()> {
        // inside the write the messages alone; the error names the final path
        let e = |m: String| std::io::Error::other(m);
        let root = BitMapBackend::new(tmp, (1200, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
        let (top, bottom) = root.split_vertically(480);
        let fmax = rows
            .iter()
            .map(|r| r.s.shear_belt_n / 1e3)
            .chain(site_shear_kn)
            .fold(10.0, f64::max)
            * 1.15;
        let fmin = rows
            .iter()
            .map(|r| r.s.shear_belt_n / 1e3)
            .fold(0.0, f64::min);
        let mut c = ChartBuilder::on(&top)
            .caption(title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t1, fmin..fmax)
            .map_err(|x| e(x.to_string()))?;
        c.configure_mesh()
            .y_desc("horizontal shear force on the belt [kN]")
            .draw()
            .map_err(|x| e(x.to_string()))?;
        c.draw_series(LineSeries::new(
            rows.iter().map(|r| (r.s.t_s, r.s.shear_belt_n / 1e3)),
            BLUE.stroke_width(2),
        ))
        .map_err(|x| e(x.to_string()))?
        .label("DEM: belt (coal-rubber), −Fx")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
        c.draw_series(LineSeries::new(
            rows.iter().map(|r| {
                (
                    r.s.t_s,
                    r.s.fx_hopper_n / 1e3 + r.s.fx_skirts_n / 1e3 + r.s.fx_gate_n / 1e3,
                )
            }),
            GREEN.stroke_width(1),
        ))
        .map_err(|x| e(x.to_string()))?
        .label("DEM: liners + skirts + gate, Fx")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], GREEN));
        if let Some(f) = site_shear_kn {
            c.draw_series(LineSeries::new([(0.0, f), (t1, f)], RED.stroke_width(1)))
                .map_err(|x| e(x.to_string()))?
                .label(format!("site {f} kN (seed 9.4)"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        }
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(x.to_string()))?;
        let qmax = rows
            .iter()
            .map(|r| r.gate_flow_tph.max(r.discharge_flow_tph))
            .chain(site_capacity_tph)
            .fold(100.0, f64::max)
            * 1.15;
        let qmin = rows.iter().map(|r| r.gate_flow_tph).fold(0.0, f64::min);
        let mut c2 = ChartBuilder::on(&bottom)
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t1, qmin..qmax)
            .map_err(|x| e(x.to_string()))?;
        c2.configure_mesh()
            .x_desc("simulated time [s] (fill, belt ramp, steady)")
            .y_desc("mass flow [t/h]")
            .draw()
            .map_err(|x| e(x.to_string()))?;
        c2.draw_series(LineSeries::new(
            rows.iter().map(|r| (r.s.t_s, r.gate_flow_tph)),
            BLUE.stroke_width(2),
        ))
        .map_err(|x| e(x.to_string()))?
        .label("through the gate (Σ m·vx / Δx)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
        c2.draw_series(LineSeries::new(
            rows.iter().map(|r| (r.s.t_s, r.discharge_flow_tph)),
            BLACK.stroke_width(1),
        ))
        .map_err(|x| e(x.to_string()))?
        .label("into the discharge region (1 s window)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        if let Some(q) = site_capacity_tph {
            c2.draw_series(LineSeries::new([(0.0, q), (t1, q)], RED.stroke_width(1)))
                .map_err(|x| e(x.to_string()))?
                .label(format!("site {q} t/h"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        }
        c2.configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(x.to_string()))?;
        root.present().map_err(|x| e(x.to_string()))?;
        Ok(())
    })
    .map_err(|x| io_err(path, x))
}
