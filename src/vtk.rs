//! VTK XML PolyData (`.vtp`) output of DEM particles and wall meshes, plus `.pvd`
//! collections so ParaView opens a time series in one click.
//!
//! Particles are points (one vertex cell each) with point data `radius` \[m\],
//! `velocity` \[m/s\], `angular_velocity` \[rad/s\], `force` \[N\] (contact force, gravity
//! excluded), `id` and `material`. In ParaView use the *Point Gaussian* representation with
//! scale array `radius` (or a Glyph filter, sphere, scale by `radius`, factor 2).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use dem::{TriMesh, Vec3, World};

fn write_file(path: &Path, text: &str) -> std::io::Result<()> {
    feeder_model::atomic::write(path, text)
}

fn data_array_f64(out: &mut String, name: &str, comps: usize, vals: impl Iterator<Item = f64>) {
    let _ = writeln!(
        out,
        r#"        <DataArray type="Float64" Name="{name}" NumberOfComponents="{comps}" format="ascii">"#
    );
    for (k, v) in vals.enumerate() {
        let _ = write!(out, "{v:.9e}");
        out.push(if (k + 1) % (3 * comps.max(1)) == 0 {
            '\n'
        } else {
            ' '
        });
    }
    out.push_str("\n        </DataArray>\n");
}

fn data_array_i64(out: &mut String, name: &str, vals: impl Iterator<Item = i64>) {
    let _ = writeln!(
        out,
        r#"        <DataArray type="Int64" Name="{name}" format="ascii">"#
    );
    for (k, v) in vals.enumerate() {
        let _ = write!(out, "{v}");
        out.push(if (k + 1) % 16 == 0 { '\n' } else { ' ' });
    }
    out.push_str("\n        </DataArray>\n");
}

fn vec3s(v: &[Vec3]) -> impl Iterator<Item = f64> + '_ {
    v.iter().flat_map(|p| [p.x, p.y, p.z])
}

/// The `.vtp` text of all spheres of a world.
pub fn particles_vtp(world: &World) -> String {
    let n = world.sphere_count();
    let mut s = String::with_capacity(200 * n + 1024);
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <PolyData>\n");
    let _ = writeln!(
        s,
        r#"    <Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="0">"#
    );
    s.push_str("      <PointData Scalars=\"radius\" Vectors=\"velocity\">\n");
    data_array_f64(&mut s, "radius", 1, world.radii().iter().copied());
    data_array_f64(&mut s, "velocity", 3, vec3s(world.velocities()));
    data_array_f64(
        &mut s,
        "angular_velocity",
        3,
        vec3s(world.angular_velocities()),
    );
    data_array_f64(&mut s, "force", 3, vec3s(world.forces()));
    data_array_i64(&mut s, "id", world.ids().iter().map(|&i| i as i64));
    data_array_i64(
        &mut s,
        "material",
        world.material_indices().iter().map(|&m| m as i64),
    );
    data_array_i64(
        &mut s,
        "body",
        (0..n).map(|i| world.body_of(i).map(|b| b.0 as i64).unwrap_or(-1)),
    );
    s.push_str("      </PointData>\n      <Points>\n");
    data_array_f64(&mut s, "Points", 3, vec3s(world.positions()));
    s.push_str("      </Points>\n      <Verts>\n");
    data_array_i64(&mut s, "connectivity", 0..n as i64);
    data_array_i64(&mut s, "offsets", 1..=n as i64);
    s.push_str("      </Verts>\n    </Piece>\n  </PolyData>\n</VTKFile>\n");
    s
}

/// The `.vtp` text of a triangle mesh (`wall_id` written as cell data).
pub fn mesh_vtp(mesh: &TriMesh, wall_id: u32) -> String {
    let nv = mesh.vertices.len();
    let nt = mesh.triangles.len();
    let mut s = String::with_capacity(100 * (nv + nt) + 1024);
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <PolyData>\n");
    let _ = writeln!(
        s,
        r#"    <Piece NumberOfPoints="{nv}" NumberOfVerts="0" NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="{nt}">"#
    );
    s.push_str("      <CellData Scalars=\"wall\">\n");
    data_array_i64(&mut s, "wall", (0..nt).map(|_| wall_id as i64));
    s.push_str("      </CellData>\n      <Points>\n");
    data_array_f64(&mut s, "Points", 3, vec3s(&mesh.vertices));
    s.push_str("      </Points>\n      <Polys>\n");
    data_array_i64(
        &mut s,
        "connectivity",
        mesh.triangles
            .iter()
            .flat_map(|t| t.iter().map(|&i| i as i64)),
    );
    data_array_i64(&mut s, "offsets", (1..=nt as i64).map(|k| 3 * k));
    s.push_str("      </Polys>\n    </Piece>\n  </PolyData>\n</VTKFile>\n");
    s
}

/// Writes the particles of a world as `.vtp`.
pub fn write_particles(path: &Path, world: &World) -> std::io::Result<()> {
    write_file(path, &particles_vtp(world))
}

/// Writes a mesh as `.vtp`.
pub fn write_mesh(path: &Path, mesh: &TriMesh, wall_id: u32) -> std::io::Result<()> {
    write_file(path, &mesh_vtp(mesh, wall_id))
}

/// A `.pvd` collection: time → file, written once at the end (or after every frame).
#[derive(Debug, Default, Clone)]
pub struct PvdSeries {
    entries: Vec<(f64, String)>,
}

impl PvdSeries {
    /// An empty series.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a frame: simulated time \[s\] and file name relative to the `.pvd`.
    pub fn add(&mut self, time_s: f64, file: &str) {
        self.entries.push((time_s, file.to_string()));
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The `.pvd` text.
    pub fn to_xml(&self) -> String {
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, f) in &self.entries {
            let _ = writeln!(
                s,
                r#"    <DataSet timestep="{t:.6}" group="" part="0" file="{f}"/>"#
            );
        }
        s.push_str("  </Collection>\n</VTKFile>\n");
        s
    }

    /// Writes the `.pvd`.
    pub fn write(&self, path: &Path) -> std::io::Result<PathBuf> {
        write_file(path, &self.to_xml())?;
        Ok(path.to_path_buf())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dem::{LibraryVariant, MaterialTable, WorldConfig};

    #[test]
    fn particles_and_mesh_vtp_are_consistent() {
        let (t, ids) = MaterialTable::seed_library(LibraryVariant::Optimised, 0.5, 0.3).unwrap();
        let cfg = WorldConfig::new(Vec3::repeat(-1.0), Vec3::repeat(1.0), 1e-4);
        let mut w = World::new(cfg, t).unwrap();
        for k in 0..5 {
            w.add_sphere(
                Vec3::new(0.1 * k as f64, 0.0, 0.0),
                Vec3::x(),
                Vec3::zeros(),
                0.04,
                ids.coal,
            )
            .unwrap();
        }
        let s = particles_vtp(&w);
        assert!(s.contains(r#"NumberOfPoints="5""#));
        assert_eq!(s.matches("<DataArray").count(), 10);
        // 5 points x 3 components
        let pts = s.split("Name=\"Points\"").nth(1).unwrap();
        let body = pts.split("</DataArray>").next().unwrap();
        let nums = body.split('>').nth(1).unwrap().split_whitespace().count();
        assert_eq!(nums, 15);
        let m = TriMesh::rectangle_z(0.0, 1.0, 0.0, 1.0, 0.0).unwrap();
        let ms = mesh_vtp(&m, 3);
        assert!(ms.contains(r#"NumberOfPolys="2""#));
        let mut pvd = PvdSeries::new();
        pvd.add(0.5, "p_0001.vtp");
        assert!(pvd.to_xml().contains(r#"timestep="0.500000""#));
    }
}
