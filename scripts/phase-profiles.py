#!/usr/bin/env python3
"""Profiles of tubes at 400 per unit against the exact solution, rho, u and p over x, as SVG in
assets/ (a plain SVG writer: no plotting library needed): the water-air and liquid-gas tubes
(the study's scheme against the robust preset), Toro's test 3 and the tube (1, 5) | (0.2, 0.05)
(the study, the robust preset with the mass flux between equal masses as it was, and the robust
preset). Usage: scripts/phase-profiles.py [--only PATH-SUBSTRING]"""
import csv
import subprocess
import sys
import tempfile

BIN = "./target/release/sphview"
PLOTS = [
    ("assets/profiles-water-air.svg", "cases/hard/water-air.toml", (0.45, 0.8),
     [("study, flux within phases (as written it stops at step 95)",
       ["scheme.preset=study", "scheme.mass_flux_between_phases=false"], "#d62728"),
      ("robust", ["scheme.preset=robust"], "#1f77b4")]),
    ("assets/profiles-liquid-gas.svg", "cases/liquid-gas.toml", (0.2, 0.8),
     [("study", [], "#d62728"), ("robust", ["scheme.preset=robust"], "#1f77b4")]),
]
# The shock cases: what the flux between equal masses does to the shell behind the shock.
SHOCK_RUNS = [("study", ["scheme.preset=study"], "#d62728"),
              ("robust, flux between equal masses (the preset before)",
               ["scheme.preset=robust", "scheme.mass_flux_equal_masses=true"], "#ff9f1c"),
              ("robust", ["scheme.preset=robust"], "#1f77b4")]
OTHER_TUBE = ["phase.0.gamma=1.4", "region.0.rho=1.0", "region.0.p=5.0", "region.1.rho=0.2",
              "region.1.p=0.05", "time.t_end=0.1", "time.dt=5e-5"]
PLOTS += [
    ("assets/shocks-strong-blast-400.svg", "cases/hard/strong-blast.toml", (0.6, 0.82), SHOCK_RUNS),
    ("assets/shocks-other-tube-400.svg", "cases/air-air.toml", (0.45, 0.95),
     [(label, over[:1] + OTHER_TUBE + over[1:], colour) for label, over, colour in SHOCK_RUNS],
     "the tube (1, 5) | (0.2, 0.05), gamma 1.4, at 400 per unit, t = 0.1"),
]
FIELDS = [("rho", "density"), ("u", "velocity"), ("p", "pressure")]
W, H, PAD_L, PAD_R, PAD_T, PANEL_H, GAP = 900, 820, 90, 20, 60, 210, 40


def profile(case, over):
    out = tempfile.mkdtemp(prefix="sphview-prof-")
    args = [BIN, "--headless", "--quiet", "--case", case, "--out", out]
    for o in over:
        args += ["--set", o]
    subprocess.run(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
    rows = [r for r in csv.DictReader(open(f"{out}/profiles.csv")) if r["boundary"] == "0"]
    return sorted(rows, key=lambda r: float(r["x"]))


def esc(s):
    return s.replace("&", "&amp;").replace("<", "&lt;")


def plot(path, case, xr, runs, title=None):
    data = [(label, profile(case, over), colour) for label, over, colour in runs]
    exact = data[-1][1]
    svg = [f'<svg width="{W}" height="{H}" viewBox="0 0 {W} {H}" xmlns="http://www.w3.org/2000/svg" font-family="sans-serif">',
           f'<rect width="{W}" height="{H}" fill="#fff"/>',
           f'<text x="{W / 2}" y="24" text-anchor="middle" font-size="17">{esc(title or case + " at 400 per unit, t = t_end")}</text>']
    x0, x1 = xr
    pw = W - PAD_L - PAD_R
    for k, (f, name) in enumerate(FIELDS):
        top = PAD_T + k * (PANEL_H + GAP)
        sel = lambda rows: [r for r in rows if x0 <= float(r["x"]) <= x1]
        # The axis spans the exact values (twice their range): a run's points beyond it are
        # drawn on the frame.
        vals = [float(r[f + "_exact"]) for r in sel(exact)]
        lo, hi = min(vals), max(vals)
        if f != "rho":
            lo, hi = lo - 0.5 * (hi - lo), hi + 0.5 * (hi - lo)
        elif hi / max(lo, 1e-300) <= 50:
            lo, hi = lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo)
        if f == "rho" and hi / max(lo, 1e-300) > 50:
            # Pressures and 1000:1 densities over decades: a log axis.
            import math
            lo, hi = lo / 3, hi * 3
            tr = lambda v: math.log10(min(max(v, lo), hi))
            tlo, thi = tr(lo), tr(hi)
            label = f"{name} (log)"
        else:
            tr = lambda v, lo=lo, hi=hi: min(max(v, lo), hi)
            tlo, thi = lo, hi
            label = name
        X = lambda x: PAD_L + (x - x0) / (x1 - x0) * pw
        Y = lambda v: top + PANEL_H - (tr(v) - tlo) / ((thi - tlo) or 1) * PANEL_H
        svg.append(f'<rect x="{PAD_L}" y="{top}" width="{pw}" height="{PANEL_H}" fill="none" stroke="#999"/>')
        svg.append(f'<text x="20" y="{top + PANEL_H / 2}" font-size="13" transform="rotate(-90 20 {top + PANEL_H / 2})" text-anchor="middle">{label}</text>')
        for v in (hi, lo):
            svg.append(f'<text x="{PAD_L - 6}" y="{Y(v) + 4}" font-size="11" text-anchor="end">{v:.3g}</text>')
        for t in range(6):
            x = x0 + (x1 - x0) * t / 5
            svg.append(f'<text x="{X(x)}" y="{top + PANEL_H + 14}" font-size="11" text-anchor="middle">{x:.2f}</text>')
        pts = " ".join(f"{X(float(r['x'])):.1f},{Y(float(r[f + '_exact'])):.1f}" for r in sel(exact))
        svg.append(f'<polyline points="{pts}" fill="none" stroke="#000" stroke-width="1.5"/>')
        for _, rows, colour in data:
            for r in sel(rows):
                svg.append(f'<circle cx="{X(float(r["x"])):.1f}" cy="{Y(float(r[f])):.1f}" r="1.6" fill="{colour}"/>')
    ly = H - 22
    items = [("exact", "#000")] + [(label, colour) for label, _, colour in data]
    lx = PAD_L
    for label, colour in items:
        svg.append(f'<rect x="{lx}" y="{ly - 9}" width="12" height="10" fill="{colour}"/>')
        svg.append(f'<text x="{lx + 16}" y="{ly}" font-size="12">{esc(label)}</text>')
        lx += 30 + 7 * len(label)
    svg.append("</svg>")
    open(path, "w").write("\n".join(svg) + "\n")
    print("wrote", path)


ONLY = sys.argv[sys.argv.index("--only") + 1] if "--only" in sys.argv else ""
for path, case, xr, runs, *title in PLOTS:
    if ONLY in path:
        plot(path, case, xr, runs, *title)
