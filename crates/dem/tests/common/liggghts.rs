//! LIGGGHTS 3.8 as a peer code in the slow tests: whether it is installed, running one of the
//! shared decks (`crates/dem/bench/*.in`) in a scratch directory with `-var` overrides, and
//! the files the decks read and write (granular data files, ASCII STL, `fix ave/time`
//! output, custom dumps). Invocation as `feeder bench dem` (docs/dem-engine.md):
//! `liggghts -in DECK -log none -var NAME VALUE …`, one process.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Instant;

use dem::{TriMesh, Vec3};

/// Whether `liggghts` can be started (it is run in the temp dir: LIGGGHTS writes
/// `log.liggghts` into its working directory).
pub fn available() -> bool {
    Command::new("liggghts")
        .current_dir(std::env::temp_dir())
        .arg("-h")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok()
}

/// The line a peer test prints when LIGGGHTS is absent: the test then returns without
/// asserting the comparison, and says so.
pub fn skip_notice(test: &str) {
    eprintln!(
        "SKIPPED {test}: LIGGGHTS not found (`apt-get install -y liggghts openmpi-bin`, \
         docs/dem-engine.md); the comparison with the peer code was NOT made"
    );
}

/// A finished LIGGGHTS run: its scratch directory (kept until the value is dropped), its
/// standard output and its wall time.
pub struct Run {
    /// Scratch directory holding the deck, its inputs and its outputs.
    pub dir: PathBuf,
    /// Standard output (thermo lines, `print` lines).
    pub stdout: String,
    /// Wall time of the run \[s\].
    pub wall_s: f64,
}

impl Run {
    /// A file the deck wrote.
    pub fn read(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir.join(name))
            .unwrap_or_else(|e| panic!("LIGGGHTS output {name} in {}: {e}", self.dir.display()))
    }
}

impl Drop for Run {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// Runs `deck` (a file name in `crates/dem/bench/`) in a fresh scratch directory holding
/// `files` (name, contents), with `-var` overrides `vars`; panics with LIGGGHTS' last
/// lines if it fails or does not print `done_marker`.
pub fn run_deck(
    deck: &str,
    files: &[(&str, String)],
    vars: &[(&str, String)],
    done_marker: &str,
) -> Run {
    static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("dem-liggghts-{}-{k}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch directory");
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("bench")
        .join(deck);
    std::fs::copy(&src, dir.join(deck)).unwrap_or_else(|e| panic!("{}: {e}", src.display()));
    for (name, text) in files {
        std::fs::write(dir.join(name), text).expect("deck input");
    }
    let mut cmd = Command::new("liggghts");
    cmd.current_dir(&dir).args(["-in", deck, "-log", "none"]);
    for (name, value) in vars {
        cmd.args(["-var", name, value]);
    }
    let t0 = Instant::now();
    let out = cmd.output().expect("starting liggghts");
    let run = Run {
        dir,
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        wall_s: t0.elapsed().as_secs_f64(),
    };
    if !out.status.success() || !run.stdout.contains(done_marker) {
        let tail: Vec<&str> = run.stdout.lines().rev().take(15).collect();
        panic!(
            "liggghts {deck} failed ({}):\n{}\n{}",
            out.status,
            tail.into_iter().rev().collect::<Vec<_>>().join("\n"),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    run
}

/// One sphere of a LIGGGHTS granular data file.
pub struct DataAtom {
    /// Atom type (1-based material index of the deck).
    pub atom_type: u32,
    /// Centre \[m\].
    pub x: Vec3,
    /// Velocity \[m/s\].
    pub v: Vec3,
    /// Radius \[m\].
    pub radius: f64,
    /// Particle density \[kg/m³\].
    pub density: f64,
}

/// A `read_data` file for `atom_style granular`: box `lo`–`hi`, `n_types` atom types, the
/// atoms (ids 1…N in order) with their velocities (angular velocity zero). Numbers are
/// written with Rust's shortest round-trip formatting, so LIGGGHTS reads the same doubles.
pub fn data_file(lo: Vec3, hi: Vec3, n_types: u32, atoms: &[DataAtom]) -> String {
    let mut s = format!(
        "LIGGGHTS data file (crates/dem/tests)\n\n{} atoms\n{n_types} atom types\n\n\
         {:?} {:?} xlo xhi\n{:?} {:?} ylo yhi\n{:?} {:?} zlo zhi\n\nAtoms\n\n",
        atoms.len(),
        lo.x,
        hi.x,
        lo.y,
        hi.y,
        lo.z,
        hi.z
    );
    for (k, a) in atoms.iter().enumerate() {
        // atom-ID atom-type diameter density x y z
        writeln!(
            s,
            "{} {} {:?} {:?} {:?} {:?} {:?}",
            k + 1,
            a.atom_type,
            2.0 * a.radius,
            a.density,
            a.x.x,
            a.x.y,
            a.x.z
        )
        .unwrap();
    }
    s.push_str("\nVelocities\n\n");
    for (k, a) in atoms.iter().enumerate() {
        // atom-ID vx vy vz wx wy wz
        writeln!(s, "{} {:?} {:?} {:?} 0 0 0", k + 1, a.v.x, a.v.y, a.v.z).unwrap();
    }
    s
}

/// An ASCII STL of a mesh (LIGGGHTS 3.8 reads ASCII STL).
pub fn stl_ascii(name: &str, mesh: &TriMesh) -> String {
    let mut s = format!("solid {name}\n");
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| mesh.vertices[i as usize]);
        let n = (b - a).cross(&(c - a)).normalize();
        writeln!(
            s,
            " facet normal {:?} {:?} {:?}\n  outer loop",
            n.x, n.y, n.z
        )
        .unwrap();
        for p in [a, b, c] {
            writeln!(s, "   vertex {:?} {:?} {:?}", p.x, p.y, p.z).unwrap();
        }
        s.push_str("  endloop\n endfacet\n");
    }
    writeln!(s, "endsolid {name}").unwrap();
    s
}

/// The rows of a `fix ave/time` file (comment lines skipped): the time step, then the values.
pub fn ave_time_rows(text: &str) -> Vec<(u64, Vec<f64>)> {
    text.lines()
        .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let mut t = l.split_whitespace();
            let step = t
                .next()
                .and_then(|v| v.parse().ok())
                .expect("ave/time step");
            let vals = t.map(|v| v.parse().expect("ave/time value")).collect();
            (step, vals)
        })
        .collect()
}

/// The atoms of a `write_dump … custom … id x y z radius` file: (position, radius).
pub fn dump_spheres(text: &str) -> Vec<(Vec3, f64)> {
    let mut lines = text.lines();
    for l in lines.by_ref() {
        if l.starts_with("ITEM: ATOMS") {
            break;
        }
    }
    lines
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .map(|x| x.parse().expect("dump value"))
                .collect();
            (Vec3::new(v[1], v[2], v[3]), v[4])
        })
        .collect()
}
