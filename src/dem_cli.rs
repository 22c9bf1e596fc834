//! `feeder dem --example belt-heap`: a heap of coal poured onto a belt that then starts,
//! written as VTK every N steps (ParaView: open `particles.pvd` and the `mesh_*.vtp`).
//!
//! The feeder-scale DEM will take over `feeder dem SCENARIO`; this module only
//! holds the engine demonstration.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use dem::{
    ClumpTemplate, LibraryVariant, MaterialTable, ParticleSpec, Region, Shape, SizeDistribution,
    Source, TriMesh, Vec3, World, WorldConfig,
};

use crate::vtk;

/// Options of the belt-heap example.
#[derive(Debug, Clone)]
pub struct BeltHeapOptions {
    /// Output folder (created).
    pub out: PathBuf,
    /// Write a VTK frame every this many steps.
    pub every: u64,
    /// Simulated time \[s\].
    pub t_end_s: f64,
    /// Final belt speed \[m/s\].
    pub belt_speed_m_s: f64,
    /// Rayon threads (0 = all cores).
    pub threads: usize,
}

impl Default for BeltHeapOptions {
    fn default() -> Self {
        Self {
            out: PathBuf::from("out/belt-heap"),
            every: 200,
            t_end_s: 4.0,
            belt_speed_m_s: 0.7,
            threads: 0,
        }
    }
}

/// Belt speed of the example: at rest while the heap forms (t < 1 s), linear ramp to the
/// final speed over 1 s (like the seed's 4 s start-up, shortened), then constant.
pub fn belt_speed(t_s: f64, v_final: f64) -> f64 {
    (t_s - 1.0).clamp(0.0, 1.0) * v_final
}

/// Builds the example world: a 2.5 m × 1 m rubber belt (mesh, conveyor velocity along +x),
/// steel skirt plates and back plate (meshes), a pour source of coal spheres and two-sphere
/// clumps above the tail, and a discharge region below the open head end. Materials: the
/// shipped library (seed Tables 13/15, optimised G 1e6), μs 0.5 and μr 0.3 (the shared
/// LIGGGHTS deck's values; the seed gives none).
pub fn belt_heap_world() -> Result<(World, dem::WallId, dem::DischargeId)> {
    let (t, ids) = MaterialTable::seed_library(LibraryVariant::Optimised, 0.5, 0.3)?;
    let r_min = 0.02;
    let dt = 0.15 * t.material(ids.coal)?.rayleigh_time_s(r_min);
    let mut cfg = WorldConfig::new(Vec3::new(-0.2, -0.7, -0.8), Vec3::new(3.5, 0.7, 1.6), dt);
    cfg.skin_m = 0.005;
    let mut w = World::new(cfg, t)?;
    let belt = w.add_mesh(TriMesh::rectangle_z(0.0, 2.5, -0.5, 0.5, 0.0)?, ids.rubber)?;
    for y in [-0.4, 0.4] {
        w.add_mesh(
            TriMesh::quad(
                Vec3::new(0.0, y, 0.01),
                Vec3::new(2.5, y, 0.01),
                Vec3::new(2.5, y, 0.45),
                Vec3::new(0.0, y, 0.45),
            )?,
            ids.steel,
        )?;
    }
    w.add_mesh(
        TriMesh::quad(
            Vec3::new(0.0, -0.4, 0.0),
            Vec3::new(0.0, 0.4, 0.0),
            Vec3::new(0.0, 0.4, 1.4),
            Vec3::new(0.0, -0.4, 1.4),
        )?,
        ids.steel,
    )?;
    let region = Region::Box {
        min: Vec3::new(0.1, -0.35, 0.6),
        max: Vec3::new(0.9, 0.35, 1.3),
    };
    w.add_source(Source {
        region: region.clone(),
        particle: ParticleSpec {
            shape: Shape::Sphere(SizeDistribution::Uniform {
                min: r_min,
                max: 0.03,
            }),
            material: ids.coal,
        },
        mass_rate_kg_s: 160.0,
        total_mass_kg: 160.0,
        velocity_m_s: Vec3::new(0.0, 0.0, -1.0),
        seed: 1,
        interval_steps: 50,
    })?;
    let tid = w.add_clump_template(ClumpTemplate::new(
        &[Vec3::new(-0.012, 0.0, 0.0), Vec3::new(0.012, 0.0, 0.0)],
        &[0.022, 0.022],
    )?);
    w.add_source(Source {
        region,
        particle: ParticleSpec {
            shape: Shape::Clump {
                template: tid,
                scale: SizeDistribution::Uniform { min: 0.9, max: 1.2 },
            },
            material: ids.coal,
        },
        mass_rate_kg_s: 40.0,
        total_mass_kg: 40.0,
        velocity_m_s: Vec3::new(0.0, 0.0, -1.0),
        seed: 2,
        interval_steps: 50,
    })?;
    let dis = w.add_discharge_region(Vec3::new(2.55, -0.7, -0.8), Vec3::new(3.5, 0.7, -0.3));
    Ok((w, belt, dis))
}

/// Runs the example and writes `particles_NNNNNN.vtp`, `particles.pvd`, `mesh_K.vtp`,
/// `belt_force.csv` into `opts.out`. Returns the paths written.
pub fn run_belt_heap(opts: &BeltHeapOptions, log: &mut dyn Write) -> Result<Vec<PathBuf>> {
    if opts.every == 0 {
        bail!("--every must be >= 1");
    }
    if !(opts.t_end_s > 0.0 && opts.t_end_s.is_finite()) {
        bail!("--time must be > 0 (got {})", opts.t_end_s);
    }
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("creating output folder {}", opts.out.display()))?;
    let (mut w, belt, dis) = belt_heap_world()?;
    w.set_num_threads(opts.threads)?;
    let mut written = vec![];
    for k in 0..w.wall_count() {
        if let dem::WallShape::Mesh(m) = w.wall_shape(dem::WallId(k as u32))? {
            let p = opts.out.join(format!("mesh_{k}.vtp"));
            vtk::write_mesh(&p, m, k as u32).with_context(|| p.display().to_string())?;
            written.push(p);
        }
    }
    let csv_path = opts.out.join("belt_force.csv");
    // a few rows per frame: kept in memory and written at the end, atomically
    let mut csv = Vec::new();
    writeln!(
        csv,
        "t_s,v_belt_mps,f_belt_x_n,f_belt_z_n,spheres,bodies,discharged_kg"
    )?;
    let mut pvd = vtk::PvdSeries::new();
    let steps = (opts.t_end_s / w.time_step_s()).ceil() as u64;
    writeln!(
        log,
        "belt-heap: dt {:.3e} s, {steps} steps, frame every {} steps -> {}",
        w.time_step_s(),
        opts.every,
        opts.out.display()
    )?;
    let started = std::time::Instant::now();
    for s in 0..=steps {
        if s > 0 {
            let v = belt_speed(w.time_s(), opts.belt_speed_m_s);
            w.set_conveyor_velocity(belt, Vec3::new(v, 0.0, 0.0))?;
            w.step();
        }
        if s % opts.every == 0 || s == steps {
            let name = format!("particles_{s:06}.vtp");
            let p = opts.out.join(&name);
            vtk::write_particles(&p, &w).with_context(|| p.display().to_string())?;
            pvd.add(w.time_s(), &name);
            let f = w.mesh_force(belt)?;
            let d = w.discharged(dis)?;
            writeln!(
                csv,
                "{:.5},{:.4},{:.3},{:.3},{},{},{:.3}",
                w.time_s(),
                belt_speed(w.time_s(), opts.belt_speed_m_s),
                f.x,
                f.z,
                w.sphere_count(),
                w.body_count(),
                d.mass_kg
            )?;
            writeln!(
                log,
                "  t {:6.3} s  spheres {:5}  belt Fx {:8.1} N  Fz {:8.1} N  discharged {:6.1} kg",
                w.time_s(),
                w.sphere_count(),
                f.x,
                f.z,
                d.mass_kg
            )?;
        }
    }
    feeder_model::atomic::write(&csv_path, csv).with_context(|| csv_path.display().to_string())?;
    written.push(csv_path);
    written.push(pvd.write(&opts.out.join("particles.pvd"))?);
    let warn = w.check_time_step();
    writeln!(
        log,
        "done in {:.1} s wall; {} frames; time-step warnings: {}",
        started.elapsed().as_secs_f64(),
        pvd.len(),
        if warn.is_empty() {
            "none".to_string()
        } else {
            format!("{warn:?}")
        }
    )?;
    Ok(written)
}

/// Whether a path looks like a scenario (reserved for the feeder-scale DEM).
pub fn is_scenario(p: &Path) -> bool {
    p.extension().is_some_and(|e| e == "toml")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn belt_speed_ramp() {
        assert_eq!(belt_speed(0.5, 0.7), 0.0);
        assert!((belt_speed(1.5, 0.7) - 0.35).abs() < 1e-12);
        assert_eq!(belt_speed(5.0, 0.7), 0.7);
    }

    #[test]
    fn short_run_writes_frames() {
        let dir = tempfile::tempdir().unwrap();
        let opts = BeltHeapOptions {
            out: dir.path().to_path_buf(),
            every: 100,
            t_end_s: 0.1,
            belt_speed_m_s: 0.7,
            threads: 1,
        };
        let mut log = vec![];
        let files = run_belt_heap(&opts, &mut log).unwrap();
        assert!(files.iter().any(|f| f.ends_with("particles.pvd")));
        let frame = std::fs::read_to_string(dir.path().join("particles_000100.vtp")).unwrap();
        assert!(frame.contains("NumberOfPoints=\""));
        assert!(
            !frame.contains("NumberOfPoints=\"0\""),
            "particles were poured"
        );
    }
}
