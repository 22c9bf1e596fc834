"""Reads the particle snapshots `feeder dem` writes (legacy ASCII VTK, vtk/particles_*.vtk)."""
import glob, os


def snapshot_time(path):
    """Simulated time [s] from the snapshot's title line ("feeder DEM particles t = … s")."""
    with open(path) as f:
        f.readline()
        return float(f.readline().split('=')[1].split()[0])


def snapshots(vtk_dir, t0=float('-inf'), every=1):
    """The snapshot files of a run in time order, those at t >= t0, every `every`-th of them."""
    fs = sorted(glob.glob(os.path.join(vtk_dir, 'particles_*.vtk')))
    return [f for f in fs if snapshot_time(f) >= t0][::every]


def read_snapshot(path):
    """(t, positions [(x, y, z)], radii, velocities [(vx, vy, vz)]) of one snapshot."""
    lines = open(path).read().split('\n')
    t = float(lines[1].split('=')[1].split()[0])
    n = int(lines[4].split()[1])
    pos = [tuple(map(float, lines[5 + i].split())) for i in range(n)]
    kr = next(i for i, l in enumerate(lines) if l.startswith('SCALARS radius'))
    kv = next(i for i, l in enumerate(lines) if l.startswith('VECTORS velocity'))
    rad = [float(lines[kr + 2 + i]) for i in range(n)]
    vel = [tuple(map(float, lines[kv + 1 + i].split())) for i in range(n)]
    return t, pos, rad, vel
