#!/usr/bin/env python3
"""psd against LIGGGHTS on one prepared sample: peak force per stroke and energy per cycle.

usage: python3 reports/liggghts/compare.py PSD_RUN_DIR LIGGGHTS_RUN_DIR > table.md

Both directories are psd run directories (the LIGGGHTS one from `psd-fit import-liggghts`).
Peaks are the extremes of the force averaged over each sample interval (force_avg_kn: both
engines write it; the instantaneous force aliases the grain-scale chatter, and LIGGGHTS'
instantaneous force is only sampled, psd's every step); a stroke is the half cycle in which
the piston moves one way (F+ while u rises, F- while it falls). The energy of a cycle is the
loop integral of F du over the cycle, by the trapezoidal rule over the samples.
"""
import csv
import json
import math
import sys


def read(d):
    rows = list(csv.DictReader(open(f"{d}/trace.csv")))
    run = json.load(open(f"{d}/run.json"))
    t = [float(r["t_s"]) for r in rows]
    u = [float(r["u_mm"]) for r in rows]
    f = [float(r["force_avg_kn"]) for r in rows]
    return run, t, u, f


def per_cycle(run, t, u, f):
    freq, n = run["freq_hz"], int(run["cycles"])
    out = []
    for c in range(n):
        idx = [i for i in range(len(t)) if c / freq <= t[i] < (c + 1) / freq]
        up = [f[i] for i in idx if math.cos(2 * math.pi * freq * t[i]) > 0]
        down = [f[i] for i in idx if math.cos(2 * math.pi * freq * t[i]) < 0]
        e = sum(0.5 * (f[a] + f[b]) * (u[b] - u[a]) for a, b in zip(idx, idx[1:]))
        out.append((max(up), min(down), e / 1e3))
    return out


def main():
    a, b = read(sys.argv[1]), read(sys.argv[2])
    ca, cb = per_cycle(*a), per_cycle(*b)
    print("| cycle | F+ psd / LIGGGHTS kN | diff | F- psd / LIGGGHTS kN | diff | energy psd / LIGGGHTS kJ | diff |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for k, (x, y) in enumerate(zip(ca, cb)):
        d = [100 * (y[i] - x[i]) / abs(x[i]) for i in range(3)]
        print(
            f"| {k + 1} | {x[0]:.1f} / {y[0]:.1f} | {d[0]:+.1f} % | {x[1]:.1f} / {y[1]:.1f} | "
            f"{d[1]:+.1f} % | {x[2]:.2f} / {y[2]:.2f} | {d[2]:+.1f} % |"
        )
    for name, (run, *_rest) in (("psd", a), ("LIGGGHTS", b)):
        if "loading_wall_s" in run:
            w = run["loading_wall_s"]
            gs = run["grains"] * run["loading_steps"] / w
            print(f"\n{name}: {run['grains']} grains, {run['loading_steps']} loading steps, "
                  f"{w:.0f} s, {gs:.3e} grain-steps/s", end="")
        else:
            print(f"\n{name}: {run['grains']} grains, {run['loading_steps']} loading steps "
                  "(run.json has no loading_wall_s: a psd run before 2026-12-16)", end="")
    print()


if __name__ == "__main__":
    main()
