import sys, math
from vtk_snapshot import read_snapshot
# solid fraction (sphere volume by centre / cell volume) in the corners under the ledges of a VTK particle snapshot, by x band and height
path, x0, xf, wo2, bs2, side = sys.argv[1], *map(float, sys.argv[2:7])
_, pts, rad, _ = read_snapshot(path)
nb = 4; dx = (xf - x0) / nb; dz = 0.1
nz = int(math.ceil(side / dz))
vol = [[0.0] * nz for _ in range(nb)]
core = [[0.0] * nz for _ in range(nb)]
for (x, y, z), r in zip(pts, rad):
    if not (x0 <= x < xf and 0 <= z < nz * dz): continue
    b = int((x - x0) / dx); j = int(z / dz)
    v = 4 / 3 * math.pi * r ** 3
    if wo2 < abs(y) < bs2: vol[b][j] += v
    elif abs(y) <= wo2: core[b][j] += v
print('solid fraction in the corners under the ledges (|y| from %.3f to %.3f m) / in the core (|y| < %.3f)' % (wo2, bs2, wo2))
print('z [m]    ' + '  '.join(f'x {x0 + b * dx:4.1f}-{x0 + (b + 1) * dx:4.1f}' for b in range(nb)))
for j in reversed(range(nz)):
    top = min((j + 1) * dz, side) - j * dz
    cells = [f'{vol[b][j] / (2 * (bs2 - wo2) * dx * top):.2f} / {core[b][j] / (2 * wo2 * dx * top):.2f}' for b in range(nb)]
    print(f'{j * dz:.1f}-{min((j + 1) * dz, side):.3f} ' + '   '.join(f'{c:>11}' for c in cells))
