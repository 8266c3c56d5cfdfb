#!/usr/bin/env python3
"""Stability sweep of the DEM engine: extreme stiffness, pressure, grain size, wall/grain
stiffness ratio, friction and damping, each as a short damper run (preparation plus one cycle).
Writes reports/stability.md. Run from the repository root after `cargo build --release`:

    python3 reports/stability.py

Each case records whether the run finished, its ledger closure, the automatic time step, the
peak force and the wall time; a run the blow-up detector stopped shows its message.
"""
import json, os, subprocess, sys, tempfile, time

BIN = os.path.join("target", "release", "psd-fit")
COARSE = "[grains]\nradius_min_mm = 8.0\nradius_max_mm = 16.0\n"
LOAD = "[loading]\ncycles = 1\nfrequency_hz = 50.0\namplitude_mm = 10.0\n"
# a small damper for small grains (the full one would need millions of them)
MINI = ("[housing]\ndiameter_mm = 10.0\nlength_mm = 16.0\n[rod]\ndiameter_mm = 2.0\n"
        "[piston]\nbodies = [{ kind = \"sphere\", radius_mm = 2.4 }]\n"
        "[measure]\ncentres_mm = []\n[loading]\ncycles = 1\nfrequency_hz = 200.0\namplitude_mm = 1.0\n")


def walls(k):
    return "".join(f"[contact.{c}]\nkn_n_per_m = {k:g}\nks_n_per_m = {k:g}\n"
                   for c in ["grain_housing", "grain_plate", "grain_piston"])


def grain(k, extra=""):
    return f"[contact.grain_grain]\nkn_n_per_m = {k:g}\nks_n_per_m = {k:g}\n{extra}"


CASES = []
for k in [1e6, 1e7, 1e8, 1e9, 1e10]:
    p = 0.1 if k < 1e7 else 1.0
    CASES.append((f"stiffness {k:g} N/m (walls 10x), p {p} MPa", COARSE + LOAD + grain(k) + walls(10 * k)
                  + f"[pressure]\npressure_mpa = {p}\n"))
for p in [0.01, 0.1, 1.0, 10.0, 50.0]:
    k = 1e8 if p >= 10 else 1e7
    CASES.append((f"pressure {p} MPa (grain k {k:g})", COARSE + LOAD + grain(k) + walls(10 * k)
                  + f"[pressure]\npressure_mpa = {p}\n"))
for ratio in [1, 10, 100]:
    CASES.append((f"wall/grain stiffness ratio {ratio}", COARSE + LOAD + grain(1e6) + walls(1e6 * ratio)
                  + "[pressure]\npressure_mpa = 0.1\n"))
for mu in [0.0, 0.5, 1.0]:
    fr = "".join(f"[contact.{c}]\nfriction = {mu}\n" for c in ["grain_grain", "grain_housing", "grain_plate", "grain_piston"])
    CASES.append((f"friction {mu} everywhere", COARSE + LOAD + fr))
for beta in [0.0, 0.1, 0.5, 0.9]:
    d = "".join(f"[contact.{c}]\ndamping_ratio = {beta}\n" for c in ["grain_grain", "grain_housing", "grain_plate", "grain_piston"])
    CASES.append((f"damping ratio {beta}", COARSE + LOAD + d))
CASES.append(("grain radius 10-18 mm", "[grains]\nradius_min_mm = 10.0\nradius_max_mm = 18.0\n" + LOAD))
CASES.append(("grain radius 0.5-1 mm (mini damper D = 10 mm)", MINI + "[grains]\nradius_min_mm = 0.5\nradius_max_mm = 1.0\n"))


def main():
    version = subprocess.run([BIN, "--version"], capture_output=True, text=True).stdout.strip()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, (name, scene) in enumerate(CASES):
            path = os.path.join(tmp, f"case{k}.toml")
            out = os.path.join(tmp, f"case{k}")
            open(path, "w").write(scene)
            t = time.time()
            r = subprocess.run([BIN, "simulate", "--quiet", "--threads", "2", path, "--out", out],
                               capture_output=True, text=True)
            wall = time.time() - t
            if r.returncode == 0:
                j = json.load(open(os.path.join(out, "run.json")))
                rows.append((name, "finished", f"{j['energy_closure']:.1e}", f"{j['dt_s']:.2e}",
                             f"{j['peak_force_kn'][0]['max_kn']:.1f}", f"{j['grains']}",
                             f"{j['diagnostics']['nonfinite']}", f"{wall:.0f}"))
            else:
                msg = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else f"exit {r.returncode}"
                rows.append((name, "stopped: " + msg.replace("|", "/"), "-", "-", "-", "-", "-", f"{wall:.0f}"))
            print(rows[-1], file=sys.stderr)
    with open(os.path.join("reports", "stability.md"), "w") as f:
        f.write("# Stability sweep of the DEM engine\n\n")
        f.write(f"Made by `python3 reports/stability.py` with `{version}` (release build, 2 threads, "
                "a 2-core machine). Each case: the preparation, then one cycle of the piston "
                "(10 mm at 50 Hz on the coarse damper with grains 8-16 mm unless stated). "
                "Closure is |W_in - (dE_k + dE_strain + E_slip + E_dashpot)| / W_in at the end.\n\n")
        f.write("| case | outcome | closure | dt (s) | peak force cycle 1 (kN) | grains | non-finite steps | wall (s) |\n")
        f.write("| --- | --- | --- | --- | --- | --- | --- | --- |\n")
        for r in rows:
            f.write("| " + " | ".join(r) + " |\n")
    print("wrote reports/stability.md", file=sys.stderr)


if __name__ == "__main__":
    main()
