"""Steady flow under the ledges of CV404 from a run's VTK snapshots.

python3 corner_flow.py VTK_DIR T0   (snapshots at t >= T0 s; CV404: back wall 1.0 m, gate 9.72 m,
outlet half width 0.4425 m, skirts 0.975 m, ledges 0.615 m, belt 0.8 m/s)
Prints by 0.5 m bins along x: the corners' solid fraction (sphere volume by centre / cell volume)
in three heights, the corner particles' count and mean velocity in the top 0.165 m, and the mean
speed along the belt by height over x 4-9.72 m in the core and in the corners.
"""
import math, sys

from vtk_snapshot import read_snapshot, snapshots

X0, XF, WO2, BS2, SIDE, V = 1.0, 9.72, 0.4425, 0.975, 0.615, 0.8
d, t0 = sys.argv[1], float(sys.argv[2])
fs = snapshots(d, t0)
nb = int(math.ceil((XF - X0) / 0.5))
vol, top, prof = {}, {}, {}
for f in fs:
    _, pos, rad, vel = read_snapshot(f)
    for (x, y, z), r, (vx, vy, vz) in zip(pos, rad, vel):
        if not (X0 <= x < XF and 0 <= z < SIDE and abs(y) < BS2):
            continue
        corner = abs(y) > WO2
        if x >= 4.0:
            a = prof.setdefault((corner, int(z / 0.1)), [0, 0.0])
            a[0] += 1; a[1] += vx
        if not corner:
            continue
        b = min(int((x - X0) / 0.5), nb - 1)
        if z >= 0.3:
            zb = 0 if z < 0.4 else (1 if z < 0.5 else 2)
            vol[(b, zb)] = vol.get((b, zb), 0.0) + 4 / 3 * math.pi * r ** 3
        if z >= 0.45:
            a = top.setdefault(b, [0, 0.0, 0.0, 0.0])
            a[0] += 1; a[1] += vx; a[2] += vy * math.copysign(1.0, y); a[3] += vz
m = len(fs)
print(f'{m} snapshots at t >= {t0} s; corners |y| {WO2}-{BS2} m')
print('x [m]        solid z0.3-0.4 0.4-0.5 0.5-0.615 | top 0.45-0.615: n/bin  vx  vy_out  vz [mm/s]  n*vx')
for b in range(nb):
    xa, xb = X0 + 0.5 * b, min(X0 + 0.5 * (b + 1), XF)
    w = xb - xa
    sf = [vol.get((b, zb), 0.0) / m / (2 * (BS2 - WO2) * w * h) for zb, h in ((0, 0.1), (1, 0.1), (2, SIDE - 0.5))]
    a = top.get(b)
    t = (f'{a[0] / m * 0.5 / w:6.1f} {1e3 * a[1] / a[0]:5.0f} {1e3 * a[2] / a[0]:6.1f} {1e3 * a[3] / a[0]:6.1f}  {a[0] / m * 0.5 / w * a[1] / a[0] * 1e3:7.0f}'
         if a else '-')
    print(f'{xa:4.1f}-{xb:5.2f}      ' + '  '.join(f'{v:5.2f}' for v in sf) + '   | ' + t)
print('mean vx / belt over x 4-9.72 m by height: core | corners')
for zb in reversed(range(7)):
    c, k = prof.get((False, zb)), prof.get((True, zb))
    if c and k:
        print(f'z {zb / 10:.1f}-{min(zb / 10 + 0.1, SIDE):.3f}  {c[1] / c[0] / V:4.2f} | {k[1] / k[0] / V:4.2f}')
