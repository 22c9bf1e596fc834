import sys, math, glob, os
# upper-corner solid fraction (z from zlo to the side height, under the ledges) by x band, for every VTK snapshot of a run
d, x0, xf, wo2, bs2, side, zlo = sys.argv[1], *map(float, sys.argv[2:8])
nb = 4; dx = (xf - x0) / nb
print(f'solid fraction under the ledges, z {zlo}-{side} m, |y| {wo2}-{bs2} m; x bands of {dx:.2f} m from the back wall')
for f in sorted(glob.glob(os.path.join(d, 'particles_*.vtk')))[::int(sys.argv[8]) if len(sys.argv) > 8 else 1]:
    lines = open(f).read().split('\n')
    t = float(lines[1].split('=')[1].split()[0])
    n = int(lines[4].split()[1])
    k = next(i for i, l in enumerate(lines) if l.startswith('SCALARS radius'))
    vol = [0.0] * nb
    for i in range(n):
        x, y, z = map(float, lines[5 + i].split())
        if x0 <= x < xf and zlo <= z < side and wo2 < abs(y) < bs2:
            r = float(lines[k + 2 + i]); vol[int((x - x0) / dx)] += 4 / 3 * math.pi * r ** 3
    print(f't {t:6.2f} s  ' + '  '.join(f'{v / (2 * (bs2 - wo2) * dx * (side - zlo)):.3f}' for v in vol))
