//! Feeder DEM geometry generated from the scenarios: the meshes have the
//! scenario's dimensions (reference-data §5 outlet, front height, skirt width, belt length), their
//! normals point into the material, and the STL/VTK exports read back.

use dem::{TriMesh, Vec3};
use feeder_dem::geometry::{Part, generate};
use feeder_dem::{DemSettings, output, overburden_law};
use feeder_model::scenario::{Origin, Scenario};

fn settings(file: &str) -> DemSettings {
    DemSettings::from_scenario(&Scenario::builtin(file).unwrap()).unwrap()
}

fn verts(m: &TriMesh) -> &[Vec3] {
    &m.vertices
}

/// reference-data §5 table: (file, front height, outlet width, side height, skirt width).
const CASES: [(&str, f64, f64, f64, f64); 3] = [
    ("models/cv013_before.toml", 0.790, 0.890, 0.615, 1.765),
    ("models/cv014.toml", 0.990, 0.890, 0.805, 1.765),
    ("models/cv404.toml", 0.885, 0.885, 0.615, 1.950),
];

#[test]
fn meshes_have_the_scenario_dimensions() {
    for (file, front, outlet, side, skirt) in CASES {
        let g = generate(&settings(file)).unwrap();
        // belt: 16 m (seed Table 7), 2.5 m wide, flat at z = 0
        let (lo, hi) = g.mesh(Part::Belt).bounds();
        assert!(
            (hi.x - lo.x - 16.0).abs() < 1e-9,
            "{file}: belt length {}",
            hi.x - lo.x
        );
        assert!((hi.y - lo.y - 2.5).abs() < 1e-9, "{file}: belt width");
        assert!(
            lo.z.abs() < 1e-12 && hi.z.abs() < 1e-12,
            "{file}: belt not flat"
        );
        // front gate lower edge at the front height above the belt
        let gate = g.mesh(Part::Gate);
        let zmin = verts(gate)
            .iter()
            .map(|v| v.z)
            .fold(f64::INFINITY, f64::min);
        assert!(
            (zmin - front).abs() < 1e-9,
            "{file}: gate at {zmin}, expected {front}"
        );
        // skirt plates at ± skirt width / 2
        for v in verts(g.mesh(Part::Skirts)) {
            assert!(
                (v.y.abs() - skirt / 2.0).abs() < 1e-9,
                "{file}: skirt vertex at y {}",
                v.y
            );
        }
        // hopper: outlet width between the inclined walls at the side height (in the zone
        // where the sides are at `side`); the hopper length from the back wall to the gate
        let hopper = g.mesh(Part::Hopper);
        let xb = verts(hopper)
            .iter()
            .map(|v| v.x)
            .fold(f64::INFINITY, f64::min);
        let xg = verts(gate)
            .iter()
            .map(|v| v.x)
            .fold(f64::INFINITY, f64::min);
        assert!(
            (xg - xb - 8.72).abs() < 1e-9,
            "{file}: hopper length {}",
            xg - xb
        );
        // the narrowest hopper-wall vertex above the skirts is the outlet edge at the
        // unmodified side height (0.615 m for all three cases)
        let edge: Vec<&Vec3> = verts(hopper)
            .iter()
            .filter(|v| (v.z - 0.615).abs() < 1e-9)
            .collect();
        let half = edge.iter().map(|v| v.y.abs()).fold(f64::INFINITY, f64::min);
        assert!(
            (2.0 * half - outlet).abs() < 1e-9,
            "{file}: outlet width {}",
            2.0 * half
        );
        // the side height of the scenario exists as a ledge at the front of the hopper
        assert!(
            verts(hopper)
                .iter()
                .any(|v| (v.z - side).abs() < 1e-9 && (v.x - xg).abs() < 1e-9),
            "{file}: no ledge at the side height {side} at the front"
        );
    }
}

#[test]
fn cv014_has_the_section_9_2_modification() {
    // seed 9.2: cut from the front edge backwards by 1250 mm, sides +190 mm (0.615 -> 0.805)
    let g = generate(&settings("models/cv014.toml")).unwrap();
    let sk = g.mesh(Part::Skirts);
    let top = |xa: f64, xb: f64| {
        sk.vertices
            .iter()
            .filter(|v| v.x > xa && v.x < xb)
            .map(|v| v.z)
            .fold(0.0, f64::max)
    };
    let xf = g.x_front_m;
    let x0 = g.x_back_m;
    assert!((xf - g.x_mod_m - 1.25).abs() < 1e-9);
    assert!(
        (top(xf - 1.25 + 1e-6, xf - 1e-6) - 0.805).abs() < 1e-9,
        "modified zone side"
    );
    assert!(
        (top(x0 + 1e-6, xf - 1.25 - 1e-6) - 0.615).abs() < 1e-9,
        "unmodified side"
    );
    let before = generate(&settings("models/cv013_before.toml")).unwrap();
    assert!((before.x_mod_m - before.x_front_m).abs() < 1e-12);
}

#[test]
fn normals_point_into_the_material() {
    for (file, ..) in CASES {
        let g = generate(&settings(file)).unwrap();
        for (part, m) in &g.meshes {
            for t in &m.triangles {
                let p: Vec<Vec3> = t.iter().map(|&i| m.vertices[i as usize]).collect();
                let n = (p[1] - p[0]).cross(&(p[2] - p[0]));
                assert!(n.norm() > 1e-9, "{file} {part:?}: degenerate triangle");
                let n = n.normalize();
                let c = (p[0] + p[1] + p[2]) / 3.0;
                if *part == Part::Belt && (c.y.abs() > g.skirt_half_width_m || c.x < g.x_back_m) {
                    continue; // belt outside the skirts: no material there, normal must be +z
                }
                if *part == Part::Belt {
                    assert!(n.z > 0.999, "{file}: belt normal {n:?}");
                }
                assert!(
                    g.in_material_space(c + n * 0.01),
                    "{file} {part:?}: triangle at {c:?} faces away from the material (n {n:?})"
                );
            }
        }
    }
}

#[test]
fn geometry_exports_as_stl_and_vtk_and_reads_back() {
    let g = generate(&settings("models/cv014.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let files = output::write_geometry(&g, dir.path()).unwrap();
    assert_eq!(files.len(), 8);
    for (part, m) in &g.meshes {
        let back =
            TriMesh::from_stl_file(&dir.path().join(format!("{}.stl", part.name())), 1.0).unwrap();
        assert_eq!(back.triangles.len(), m.triangles.len(), "{part:?}");
        let vtk = std::fs::read_to_string(dir.path().join(format!("{}.vtk", part.name()))).unwrap();
        assert!(vtk.starts_with("# vtk DataFile Version 3.0"));
        assert!(vtk.contains(&format!(
            "POLYGONS {} {}",
            m.triangles.len(),
            4 * m.triangles.len()
        )));
    }
}

#[test]
fn roberts_law_at_the_outlet_width_is_pvod() {
    // the overburden law generalises seed 8.4.2's pvod to any hopper width; at B = BF it
    // must be calc::method2's pvod (corrected variant)
    let s = Scenario::builtin("models/cv014.toml").unwrap();
    let st = DemSettings::from_scenario(&s).unwrap();
    let (law, m2) = overburden_law(&s, &st).unwrap().unwrap();
    let bf = s.hopper.as_ref().unwrap().front_width_m;
    let p = law.pressure_pa(bf);
    assert!(
        (p - m2.pvod_pa).abs() < 1e-9 * m2.pvod_pa,
        "{p} vs {}",
        m2.pvod_pa
    );
    // plane-flow radial stress field: the pressure grows with the width up the hopper
    assert!(law.pressure_pa(2.0 * bf) > p);
}

#[test]
fn bad_dem_key_is_an_error_naming_it() {
    let base = include_str!("../models/cv014.toml");
    let text = base.replace("fine_radius_m = 0.05", "fine_radius_m = -0.05");
    let e = Scenario::from_toml(&text, Origin::Builtin("test.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("dem.fine_radius_m"), "{e}");
    let text = base.replace("overburden = \"roberts\"", "overburden = \"lid\"");
    let e = Scenario::from_toml(&text, Origin::Builtin("test.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("dem.overburden"), "{e}");
    let text = base.replace("fill_time_s = 10.0", "fill_time_sec = 10.0");
    let e = Scenario::from_toml(&text, Origin::Builtin("test.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("fill_time_sec"), "{e}");
}
