import csv, sys
# block means of the gate stream and the shear over the steady running of a feeder dem CSV
path = sys.argv[1]; t0 = float(sys.argv[2]) if len(sys.argv) > 2 else 14.0; dt = float(sys.argv[3]) if len(sys.argv) > 3 else 2.0
rows = list(csv.DictReader(open(path)))
keys = ['mass_flow_gate_tph', 'f_shear_kn', 'bed_height_m', 'gate_speed_mps', 'gate_bulk_density_kg_m3', 'lid_gain', 'outlet_load_kn', 'particles', 'mass_flow_discharge_tph']
keys = [k for k in keys if k in rows[0]]
print('block', *keys)
t = t0
tmax = max(float(r['t_s']) for r in rows)
while t < tmax - 1e-9:
    sel = [r for r in rows if t <= float(r['t_s']) < t + dt]
    if sel:
        print(f'{t:5.1f}-{t+dt:5.1f}', *[f'{sum(float(r[k]) for r in sel)/len(sel):9.3f}' for k in keys])
    t += dt
