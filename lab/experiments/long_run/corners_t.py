import sys, math
from vtk_snapshot import read_snapshot, snapshots
# upper-corner solid fraction (z from zlo to the side height, under the ledges) by x band, for every VTK snapshot of a run
d, x0, xf, wo2, bs2, side, zlo = sys.argv[1], *map(float, sys.argv[2:8])
nb = 4; dx = (xf - x0) / nb
print(f'solid fraction under the ledges, z {zlo}-{side} m, |y| {wo2}-{bs2} m; x bands of {dx:.2f} m from the back wall')
for f in snapshots(d, every=int(sys.argv[8]) if len(sys.argv) > 8 else 1):
    t, pos, rad, _ = read_snapshot(f)
    vol = [0.0] * nb
    for (x, y, z), r in zip(pos, rad):
        if x0 <= x < xf and zlo <= z < side and wo2 < abs(y) < bs2:
            vol[int((x - x0) / dx)] += 4 / 3 * math.pi * r ** 3
    print(f't {t:6.2f} s  ' + '  '.join(f'{v / (2 * (bs2 - wo2) * dx * (side - zlo)):.3f}' for v in vol))
