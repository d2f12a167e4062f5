#!/usr/bin/env python3
"""The tables of docs/hard-cases.md.

Runs every case of cases/hard, the liquid-gas tube and the 2D liquid-gas chamber headless with
the study's scheme and with the robust preset, each at two resolutions (a fixed time step
scaled with the spacing: one Courant number at both), and prints the outcome table with the
project's grid reference beside each 1D row: its L1 against the exact solution at the same
cell count (`sphview reference --cells N`). With --options it prints instead the table of the
contact options: the robust preset with each option taken away in turn, on the phase cases.

Usage: scripts/hard-cases.py [--quick] [--options] [--cases NAME,NAME] [--no-header]"""
import glob
import json
import os
import subprocess
import sys
import tempfile

import sphrun

BIN = "./target/release/sphview"
QUICK = "--quick" in sys.argv

# Two resolutions per case (per unit length).
RESOLUTIONS = {
    "leblanc": [50, 100],
    "one-two-three": [200, 400],
    "sedov": [50, 100],
    "sedov-square": [50, 100],
    "chamber-liquid-gas": [25, 50],
}
CASES = sorted(glob.glob("cases/hard/*.toml")) + ["cases/liquid-gas.toml", "cases/chamber-liquid-gas.toml"]
if "--cases" in sys.argv:
    ONLY = sys.argv[sys.argv.index("--cases") + 1].split(",")
    CASES = [c for c in CASES if os.path.basename(c)[:-5] in ONLY]
SCHEMES = [("study", ["scheme.preset=study"]), ("robust", ["scheme.preset=robust"])]


def run(case, res, over):
    """One headless run: its summary, wall time and output directory."""
    return sphrun.run(BIN, case, res, over, prefix="sphview-hard-")


def outcome(s):
    if s["status"] == "finished":
        return f"finished, {s['steps']} steps"
    if s["status"] == "blow-up":
        b = s["blow_up"]
        return f"stopped at step {b['step']} (t = {b['t']:.3g}): {b['phase']} particle, {b['what'].split(':')[0]}"
    return s["status"]


def scaled_of(s):
    """Multiphase cases are judged scaled by each field's maximum (abs / scaled = the scale)."""
    e = s.get("errors")
    if not e:
        return False
    a = [n["l1"] for f, n in e["absolute"] if f == "rho"][0]
    sc = [n["l1"] for f, n in e["scaled"] if f == "rho"][0]
    return sc > 0 and a / sc > 10


def l1s(s, scaled):
    e = s.get("errors")
    sd = s.get("sedov_errors")
    if sd:
        return [sd["disc_scaled"][f] for f in ("rho", "u", "p")]
    if not e:
        return None
    table = e["scaled"] if scaled else e["absolute"]
    d = {f: n["l1"] for f, n in table}
    return [d["rho"], d["u"], d["p"]]


def shock_of(s):
    sd = s.get("sedov_errors")
    if sd:
        return f"{sd['shock_spacings']:+.1f}" if sd["shock_spacings"] is not None else "n/a"
    e = s.get("errors") or {}
    return ", ".join(f"{d:+.1f}" for _, d in e.get("shocks", [])) or "n/a"


GRID = {}


def grid_l1(case, cells, scaled):
    """The grid reference's L1 of rho, u, p against the exact solution at `cells` per unit."""
    key = (case, cells)
    if key not in GRID:
        out = tempfile.mkdtemp(prefix="sphview-grid-")
        subprocess.run([BIN, "reference", "-q", "--case", case, "--cells", str(cells), "--out", out],
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            GRID[key] = json.load(open(f"{out}/reference.json")).get("exact_l1")
        except (OSError, ValueError):
            GRID[key] = None
    l1 = GRID[key]
    if not l1:
        return None
    return l1[1 if scaled else 0][:3]


def fmt(v):
    return "/".join(f"{x:.2e}" for x in v) if v else "n/a"


def main_table():
    if "--no-header" not in sys.argv:
        print("| case | scheme | per unit | outcome | L1 rho/u/p | shock (spacings) | wall s | grid L1 rho/u/p |")
        print("|---|---|---|---|---|---|---|---|")
    for case in CASES:
        name = os.path.basename(case)[:-5]
        resolutions = RESOLUTIONS.get(name, [400, 800])
        if QUICK:
            resolutions = resolutions[:1]
        for label, over in SCHEMES:
            for res in resolutions:
                s, wall, _ = run(case, res, over)
                scaled = scaled_of(s)
                l1 = l1s(s, scaled)
                tag = " (scaled)" if scaled or s.get("sedov_errors") else ""
                grid = grid_l1(case, res, scaled) if s["dim"] == 1 and s.get("errors") else None
                drift = s["conservation_drift"]
                if s["dim"] == 2 and not s.get("sedov_errors"):
                    extra = f" (drift: mass {drift['mass']:.0e}, momentum {drift['momentum']:.0e}, energy {drift['energy']:+.1e})"
                else:
                    extra = ""
                print(f"| {s['case']} | {label} | {res} | {outcome(s)}{extra} | {fmt(l1)}{tag} | {shock_of(s)} | {wall:.1f} | {fmt(grid)} |")
                sys.stdout.flush()


# The robust preset with one option taken away (or one alternative put in).
OPTIONS = [
    ("robust", []),
    ("- interface_pressure", ["scheme.interface_pressure=false"]),
    ("- interface_velocity", ["scheme.interface_velocity=false"]),
    ("- impedance_mean", ["scheme.impedance_mean=false"]),
    ("- viscous_heat_by_mass", ["scheme.viscous_heat_by_mass=false"]),
    ("- conduction (alpha_e = beta_e = 0)", ["scheme.alpha_e=0", "scheme.beta_e=0"]),
    ("- conduction within phases", ["scheme.conduction_between_phases=true"]),
    ("- flux within phases (rho form across)", ["scheme.mass_flux_between_phases=true"]),
    ("flux of log rho across phases", ["scheme.mass_flux_between_phases=true", "scheme.mass_flux_field=log"]),
    ("study", None),
]
PHASE_CASES = ["cases/hard/water-air.toml", "cases/liquid-gas.toml", "cases/hard/liquid-gas-1e4.toml"]


def moving(out):
    import csv
    du = dp = 0.0
    for row in csv.DictReader(open(f"{out}/profiles.csv")):
        x = float(row["x"])
        if row["boundary"] == "0" and 0.15 < x < 0.85:
            du = max(du, abs(float(row["u"]) - 100.0) / 100.0)
            dp = max(dp, abs(float(row["p"]) - 1e5) / 1e5)
    return du, dp


def options_table():
    heads = ["water-air", "liquid-gas", "liquid-gas-1e4"]
    print("| scheme | " + " | ".join(f"{h}: L1 rho/u/p (scaled), shock" for h in heads) +
          " | moving contact: max du/u, dp/p | chamber at 25 |")
    print("|---|" + "---|" * (len(heads) + 2))
    for label, over in OPTIONS:
        over = ["scheme.preset=study"] if over is None else ["scheme.preset=robust"] + over
        cells = []
        for case in PHASE_CASES:
            s, _, _ = run(case, None, over)
            if s["status"] != "finished":
                cells.append(outcome(s).split(":")[0])
                continue
            cells.append(f"{fmt(l1s(s, True))}, {shock_of(s)}")
        s, _, out = run("cases/hard/water-air-moving.toml", None, over)
        if s["status"] == "finished":
            du, dp = moving(out)
            cells.append(f"{du:.1e}, {dp:.1e}")
        else:
            cells.append(outcome(s).split(":")[0])
        s, wall, _ = run("cases/chamber-liquid-gas.toml", 25, over)
        cells.append(outcome(s).split(":")[0] if s["status"] != "finished" else f"finished ({wall:.0f} s)")
        print(f"| {label} | " + " | ".join(cells) + " |")
        sys.stdout.flush()


if "--options" in sys.argv:
    options_table()
else:
    main_table()
