#!/usr/bin/env python3
"""Issue 17's profiles, the study's scheme against the robust preset against the exact solution,
as SVG in assets/ (matplotlib):

  assets/shocks-air-air-contact-400.svg, -3200.svg   rho and p near the air-air contact
  assets/shocks-sedov-50.svg, -100.svg               Sedov's ring means of rho and p against r
  assets/shocks-sedov-front-by-direction.svg         the robust Sedov front by direction, the
                                                     deposit in a square and in a disc

"study" is the case file as shipped (cases/air-air.toml is the study's case) or, for Sedov,
`scheme.preset=study`; "robust" is `scheme.preset=robust`. The tubes' dt is scaled with the
spacing from 1e-4 at 400, as tests/shocks.rs does. The 3200 and Sedov 100 runs take a minute or
two each on two cores.

Usage: python3 scripts/shock-profiles.py [--only SUBSTRING] [--bin target/release/sphview]
"""
import argparse
import json
import math
import os
import subprocess
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

STUDY, ROBUST, EXACT = "#1f77b4", "#ff7f0e", "black"


def run(binary, case, sets):
    out = tempfile.mkdtemp(prefix="sphview-shock-")
    args = [binary, "--headless", "--quiet", "--case", case, "--out", out]
    for s in sets:
        args += ["--set", s]
    subprocess.run(args, stdout=subprocess.DEVNULL, check=True)
    return out


def tube(binary, per_unit, path):
    dt = 1e-4 * 400 / per_unit
    res = [f"resolution.per_unit_length={per_unit}", f"time.dt={dt}"]
    runs = [("study", [], STUDY), ("robust", ["scheme.preset=robust"], ROBUST)]
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5.2))
    exact = None
    for label, sets, colour in runs:
        d = pd.read_csv(os.path.join(run(binary, "cases/air-air.toml", sets + res), "profiles.csv"))
        d = d[(d.boundary == 0) & (d.x > 0.64) & (d.x < 0.70)].sort_values("x")
        exact = d
        for ax, f in zip(axes, ["rho", "p"]):
            ax.plot(d.x, d[f], ".-", ms=2.5, lw=0.8, color=colour, label=label)
    finish(fig, axes, exact.x, exact, f"air-air at {per_unit} per unit, t = 0.2: the contact", "x", path)


def finish(fig, axes, coord, exact, title, xlabel, path):
    """The exact profile over the runs' curves, labels and the file."""
    for ax, f in zip(axes, ["rho", "p"]):
        ax.plot(coord, exact[f + "_exact"], "-", lw=1.2, color=EXACT, label="exact")
        ax.set_ylabel(f)
    axes[0].legend(fontsize=8)
    axes[0].set_title(title, fontsize=10)
    axes[1].set_xlabel(xlabel)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def rings(d, dr):
    """Ring means of the fluid's fields (and of the exact profile at the particles) in rings
    of width dr."""
    d = d.copy()
    d["ring"] = (d.r / dr).astype(int)
    return d.groupby("ring").mean(numeric_only=True)


def sedov(binary, per_unit, path):
    res = [f"resolution.per_unit_length={per_unit}"]
    runs = [("study", ["scheme.preset=study"], STUDY), ("robust", ["scheme.preset=robust"], ROBUST)]
    dr = 1.0 / per_unit
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5.2))
    exact = None
    for label, sets, colour in runs:
        d = pd.read_csv(os.path.join(run(binary, "cases/hard/sedov.toml", sets + res), "radial.csv"))
        m = rings(d, dr)
        exact = d.sort_values("r")
        for ax, f in zip(axes, ["rho", "p"]):
            ax.plot(m.r, m[f], ".-", ms=3, lw=0.8, color=colour, label=f"{label} (ring means, dr = {dr:g})")
    axes[1].set_xlim(0, 1.0)
    finish(fig, axes, exact.r, exact, f"Sedov blast at {per_unit} per unit, t = 0.6", "r", path)


def sedov_directions(binary, path):
    """The front's offset in each sector (summary.json's sector_shock_spacings) against the
    sector's angle: the square deposit's corners against the disc, at 50 and 100 per unit."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    cases = [("square", "cases/hard/sedov-square.toml", STUDY), ("disc", "cases/hard/sedov.toml", ROBUST)]
    for label, case, colour in cases:
        for res, style in [(50, "o--"), (100, "s-")]:
            out = run(binary, case, ["scheme.preset=robust", f"resolution.per_unit_length={res}"])
            sd = json.load(open(os.path.join(out, "summary.json")))["sedov_errors"]
            f = sd["sector_shock_spacings"]
            ang = [360.0 * k / len(f) for k in range(len(f))]
            spread = sd["shock_spread_spacings"]
            ax.plot(ang, [math.nan if v is None else v for v in f], style, ms=3.5, lw=0.9, color=colour,
                    label=f"{label}, {res} per unit (spread {spread:.2f})")
    for a in range(45, 360, 90):
        ax.axvline(a, color="grey", lw=0.5, ls=":")
    ax.axhline(0.0, color=EXACT, lw=1.0)
    ax.set_xlabel("sector centre, degrees from +x (dotted: the diagonals)")
    ax.set_ylabel("front - exact R (spacings)")
    ax.set_xlim(-5, 345)
    ax.set_title("Sedov, robust preset, t = 0.6: the shock's front by direction", fontsize=10)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default="", help="draw only the plots whose path holds this")
    ap.add_argument("--bin", default="target/release/sphview", help="the sphview binary")
    a = ap.parse_args()
    plots = [
        ("assets/shocks-air-air-contact-400.svg", lambda p: tube(a.bin, 400, p)),
        ("assets/shocks-air-air-contact-3200.svg", lambda p: tube(a.bin, 3200, p)),
        ("assets/shocks-sedov-50.svg", lambda p: sedov(a.bin, 50, p)),
        ("assets/shocks-sedov-100.svg", lambda p: sedov(a.bin, 100, p)),
        ("assets/shocks-sedov-front-by-direction.svg", lambda p: sedov_directions(a.bin, p)),
    ]
    for path, draw in plots:
        if a.only in path:
            draw(path)
            print(path)


if __name__ == "__main__":
    main()
