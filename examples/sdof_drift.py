#!/usr/bin/env python3
"""Peak drift of a single-storey frame with and without the sand damper, in OpenSees.

One command, from the repository root:

    python3 examples/sdof_drift.py

It makes examples/.venv with openseespy and matplotlib on first use (PyPI), exports the default
law's OpenSees card with `psd-fit export` (cargo builds psd-fit if needed), and runs the frame
(50 t on a storey spring of period 0.5 s, 2 % mass-proportional damping) under an earthquake-like ground
motion (random-phase sines of 0.5-5 Hz under the envelope t exp(-t / 2 s), 12 s) scaled to peak
ground accelerations of 0.05-0.5 g, bare and with one damper at 1 MPa and at 3 MPa: the whole
law (Phi_u(|u|), memory, degradation) through OpenSees' genericClient element served by
`psd-fit serve-opensees`, and the two cards `psd-fit export` writes for a 60 mm stroke: the
single BoucWen card and the two-part card (a Parallel of a steady and a virgin BoucWen).
Writes examples/sdof_drift.png and examples/sdof_drift.csv.

The cards are equivalents of the law at one amplitude (their headers state their errors
against the full law); tests/opensees.rs checks the same SDOF set-up in CI.
"""

import math
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HERE = os.path.join(ROOT, "examples")
VENV = os.path.join(HERE, ".venv")


def ensure_packages():
    """Re-run this script in examples/.venv, made with openseespy and matplotlib if missing."""
    try:
        import matplotlib  # noqa: F401
        import openseespy  # noqa: F401
        return
    except ImportError:
        pass
    python = os.path.join(VENV, "bin", "python")
    if os.path.abspath(sys.executable) == os.path.abspath(python):
        sys.exit("examples/.venv lacks openseespy or matplotlib: remove it and run again")
    if not os.path.exists(python):
        subprocess.check_call([sys.executable, "-m", "venv", VENV])
    subprocess.check_call([python, "-m", "pip", "install", "--quiet", "openseespy", "matplotlib"])
    os.execv(python, [python] + sys.argv)


def load_opensees():
    """Import openseespy after preloading the libraries its wheel ships (libblas on Debian)."""
    import ctypes
    import glob
    import importlib.util

    spec = importlib.util.find_spec("openseespylinux")
    if spec is not None:
        lib = os.path.join(spec.submodule_search_locations[0], "lib")
        for so in sorted(glob.glob(os.path.join(lib, "*.so*"))):
            try:
                ctypes.CDLL(so, mode=ctypes.RTLD_GLOBAL)
            except OSError:
                pass
    import openseespy.opensees as ops

    return ops


def export_card(p_mpa, out):
    """The default law's OpenSees card for a 60 mm stroke at p_mpa (psd-fit export)."""
    subprocess.check_call(
        ["cargo", "run", "--release", "--quiet", "--", "export", "data/law/default.json",
         "--format", "opensees-py", "--p-mpa", str(p_mpa), "--amplitudes-mm", "60",
         "--tag-base", "10", "--out", out],
        cwd=ROOT,
    )


class LawServer:
    """`psd-fit serve-opensees` for one genericClient element: the whole law at p_mpa."""

    def __init__(self, p_mpa):
        self.proc = subprocess.Popen(
            ["cargo", "run", "--release", "--quiet", "--", "serve-opensees",
             "data/law/default.json", "--p-mpa", str(p_mpa), "--port", "0"],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        line = self.proc.stdout.readline()
        if not line.startswith("listening on "):
            raise RuntimeError("psd-fit serve-opensees did not start: %r" % line)
        self.port = int(line.rsplit(":", 1)[1])

    def wait(self):
        if self.proc.wait(timeout=30) != 0:
            raise RuntimeError("psd-fit serve-opensees failed")


def ground_motion(dt, pga):
    """The earthquake-like record (m/s^2), the same every run (a fixed congruential sequence)."""
    seed = 12345
    waves = []
    for i in range(40):
        seed = (seed * 6364136223846793005 + 1442695040888963407) % 2**64
        waves.append((0.5 + 4.5 * i / 39.0, 2.0 * math.pi * (seed >> 11) / 2**53))
    ag = []
    for k in range(int(round(12.0 / dt))):
        t = k * dt
        ag.append(t * math.exp(-t / 2.0) * sum(math.sin(2 * math.pi * f * t + ph) for f, ph in waves))
    peak = max(abs(a) for a in ag)
    return [a * pga * 9.81 / peak for a in ag]


def peak_drift(ops, damper, ag, dt):
    """Peak |u| (m) and the damper's peak |F| (N) of the frame. damper: None (bare), a card
    (a pair: the card module and "single" or "two-part", in parallel with the storey spring) or
    a p in MPa (the whole law, a genericClient element beside the spring)."""
    m = 5.0e4
    k = m * (2.0 * math.pi / 0.5) ** 2
    ops.wipe()
    ops.model("basic", "-ndm", 1, "-ndf", 1)
    ops.node(1, 0.0)
    ops.node(2, 0.0)
    ops.fix(1, 1)
    ops.mass(2, m)
    ops.uniaxialMaterial("Elastic", 1, k)
    mats = [1]
    server = None
    if isinstance(damper, (int, float)):
        server = LawServer(damper)
        ops.element("genericClient", 2, "-node", 1, 2, "-dof", 1, "-dof", 1,
                    "-server", server.port, "127.0.0.1")
    elif damper is not None:
        card, kind = damper
        tags = card.define_materials() if kind == "single" else card.define_two_part_materials()
        mats.append(tags[60])
    ops.uniaxialMaterial("Parallel", 100, *mats)
    ops.element("zeroLength", 1, 1, 2, "-mat", 100, "-dir", 1)
    omega = 2.0 * math.pi / 0.5
    # 2 % of critical at the frame's period, mass-proportional (a stiffness-proportional term
    # would follow the damper's elastic stiffness)
    ops.rayleigh(2.0 * 0.02 * omega, 0.0, 0.0, 0.0)
    ops.timeSeries("Path", 1, "-dt", dt, "-values", *ag)
    ops.pattern("UniformExcitation", 1, 1, "-accel", 1)
    ops.constraints("Plain")
    ops.numberer("Plain")
    ops.system("BandGeneral")
    ops.test("NormDispIncr", 1e-10, 50)
    ops.algorithm("Newton")
    ops.integrator("Newmark", 0.5, 0.25)
    ops.analysis("Transient")
    u_max = f_max = 0.0
    for _ in ag:
        if ops.analyze(1, dt) != 0:
            raise RuntimeError("an analysis step failed")
        u = ops.nodeDisp(2, 1)
        u_max = max(u_max, abs(u))
        f = ops.eleForce(2)[1] if server else ops.eleForce(1)[1] - k * u
        f_max = max(f_max, abs(f))
    ops.wipe()
    if server:
        server.wait()
    return u_max, f_max


def main():
    ensure_packages()
    ops = load_opensees()
    import importlib.util

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = os.path.join(HERE, "out")
    os.makedirs(out, exist_ok=True)
    cards = {}
    for p in (1, 3):
        path = os.path.join(out, f"card_p{p}.py")
        export_card(p, path)
        spec = importlib.util.spec_from_file_location(f"card_p{p}", path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        cards[p] = mod
    dt = 0.005
    pgas = [0.05, 0.1, 0.2, 0.3, 0.4, 0.5]
    rows = []
    for pga in pgas:
        ag = ground_motion(dt, pga)
        bare, _ = peak_drift(ops, None, ag, dt)
        row = [pga, bare * 1e3]
        for p in (1, 3):
            u, f = peak_drift(ops, (cards[p], "single"), ag, dt)
            row += [u * 1e3, f / 1e3]
        for p in (1, 3):
            u, f = peak_drift(ops, p, ag, dt)
            row += [u * 1e3, f / 1e3]
        for p in (1, 3):
            u, f = peak_drift(ops, (cards[p], "two-part"), ag, dt)
            row += [u * 1e3, f / 1e3]
        rows.append(row)
        print("PGA %.2f g: peak drift bare %.1f mm; 60 mm card: 1 MPa %.1f mm (%.1f kN), "
              "3 MPa %.1f mm (%.1f kN); whole law: 1 MPa %.1f mm (%.1f kN), "
              "3 MPa %.1f mm (%.1f kN); 60 mm two-part card: 1 MPa %.1f mm (%.1f kN), "
              "3 MPa %.1f mm (%.1f kN)" % tuple(row))
    with open(os.path.join(HERE, "sdof_drift.csv"), "w") as f:
        # the single card's columns keep their names; the whole law's and the two-part card's
        # follow them
        f.write("pga_g,drift_bare_mm,drift_p1_mm,damper_p1_kn,drift_p3_mm,damper_p3_kn,"
                "drift_p1_law_mm,damper_p1_law_kn,drift_p3_law_mm,damper_p3_law_kn,"
                "drift_p1_2part_mm,damper_p1_2part_kn,drift_p3_2part_mm,damper_p3_2part_kn\n")
        for r in rows:
            f.write(",".join("%.6g" % x for x in r) + "\n")
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    ax.plot(pgas, [r[1] for r in rows], "o-", label="no damper")
    ax.plot(pgas, [r[6] for r in rows], "s-", color="C1", label="p = 1 MPa, whole law")
    ax.plot(pgas, [r[2] for r in rows], "s--", color="C1", alpha=0.6, label="p = 1 MPa, 60 mm card")
    ax.plot(pgas, [r[8] for r in rows], "^-", color="C2", label="p = 3 MPa, whole law")
    ax.plot(pgas, [r[4] for r in rows], "^--", color="C2", alpha=0.6, label="p = 3 MPa, 60 mm card")
    ax.plot(pgas, [r[10] for r in rows], "x:", color="C1", label="p = 1 MPa, 60 mm two-part card")
    ax.plot(pgas, [r[12] for r in rows], "+:", color="C2", label="p = 3 MPa, 60 mm two-part card")
    ax.set_xlabel("peak ground acceleration (g)")
    ax.set_ylabel("peak storey drift (mm)")
    ax.set_title("50 t frame, T = 0.5 s, 2 % damping; default law")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(HERE, "sdof_drift.png"))
    print("wrote examples/sdof_drift.png and examples/sdof_drift.csv")


if __name__ == "__main__":
    main()
