# The default law against the seed means of the replicated DEM cases (issue 14): per cycle, F+, F- and
# energy of `psd-fit predict LAW` against the mean over the seeds of data/dem/k1.5 and k1.5-seeds, with
# the seed spread ((max - min) / mean). Run from the repository root after `cargo build --release`:
#   python3 reports/law_vs_seeds.py data/law/default.json > reports/law_vs_seeds.txt
import json, subprocess, csv, sys, glob, os, tempfile
law = sys.argv[1]
groups = {'p1-u40': (1, 40), 'p1-u60': (1, 60), 'p5-u60': (5, 60)}
def energies(u, f, cyc):
    out = []
    for c in sorted(set(cyc)):
        idx = [i for i in range(len(u)) if cyc[i] == c]
        e = 0.0
        for a, b in zip(idx, idx[1:]):
            e += 0.5 * (f[a] + f[b]) * (u[b] - u[a])
        out.append(e)
    return out
print('# python3 reports/law_vs_seeds.py %s (%s); law vs mean is (law - mean) / |mean|; MISS: beyond 10 %% and beyond the seed spread' % (law, subprocess.run(['target/release/psd-fit', '--version'], capture_output=True, text=True).stdout.strip()))
for g, (p, u0) in groups.items():
    runs = ['data/dem/k1.5/' + g] + sorted(d for d in glob.glob('data/dem/k1.5-seeds/%s-s*' % g) if os.path.exists(d + '/run.json'))
    pk = [json.load(open(r + '/run.json'))['peak_force_kn'] for r in runs]
    # energies per cycle from the trace
    es = []
    for r in runs:
        rows = list(csv.DictReader(open(r + '/trace.csv')))
        t = [float(x['t_s']) for x in rows]; u = [float(x['u_mm']) / 1e3 for x in rows]
        f = [float(x.get('force_avg_kn') or x['force_kn']) * 1e3 for x in rows]
        cyc = [int(tt * 20.0) for tt in t]
        es.append(energies(u, f, cyc)[:3])
    out = os.path.join(tempfile.mkdtemp(), '%s.csv' % g)
    subprocess.run(['target/release/psd-fit', 'predict', law, '--p-mpa', str(p), '--u0-mm', str(u0), '--freq-hz', '20', '--cycles', '3', '--out', out], check=True, capture_output=True)
    rows = list(csv.DictReader(open(out)))
    keys = list(rows[0].keys())
    tk = [k for k in keys if k.startswith('t')][0]; uk = [k for k in keys if k.startswith('u')][0]; fk = [k for k in keys if k.startswith('f') or k.startswith('F')][0]
    t = [float(x[tk]) for x in rows]; u = [float(x[uk]) / 1e3 for x in rows]; f = [float(x[fk]) * 1e3 for x in rows]
    cyc = [min(int(tt * 20.0 + 1e-9), 2) for tt in t]
    lp = [max(f[i] for i in range(len(f)) if cyc[i] == c) / 1e3 for c in range(3)]
    ln = [min(f[i] for i in range(len(f)) if cyc[i] == c) / 1e3 for c in range(3)]
    le = energies(u, f, cyc)
    print('%s (%d seeds)' % (g, len(runs)))
    for c in range(3):
        for name, lv, vals in (('F+', lp[c], [x[c]['max_kn'] for x in pk]), ('F-', ln[c], [x[c]['min_kn'] for x in pk]), ('E', le[c] / 1e3, [e[c] / 1e3 for e in es])):
            m = sum(vals) / len(vals); spread = (max(vals) - min(vals)) / abs(m)
            err = (lv - m) / abs(m)
            ok = abs(err) <= max(0.10, spread)
            print('  cycle %d %-2s law %7.1f  seeds %s  mean %7.1f  spread %5.1f%%  law vs mean %+6.1f%% %s' % (c + 1, name, lv, ' '.join('%.1f' % v for v in vals), m, 100 * spread, 100 * err, '' if abs(err) <= 0.10 else ('(within spread)' if ok else 'MISS')))
