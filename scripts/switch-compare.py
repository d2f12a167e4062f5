#!/usr/bin/env python3
"""The single-phase targets of issue 17 with each shock switch (docs/shocks.md).

Runs the air-air ladder (400 to 3200, dt scaled with the spacing), Toro's test 3, Leblanc, Sedov
and the 2D chamber headless, one thread, with each scheme of SCHEMES (the robust preset with
Morris & Monaghan's switch, as shipped, and with Cullen & Dehnen's), and prints one markdown
table: L1 and Linf of rho, the shock and contact offsets in lattice spacings (1D), Sedov's shock
offset, density peak and thermal energy within R/2 against the exact, and the chamber's L1 of
rho, p, e along +x against the grid reference.

Usage: scripts/switch-compare.py [--quick] [--bin PATH] [--only SUBSTR] [--scheme LABEL]..."""
import os
import sys

import sphrun

ARGS = sys.argv[1:]


def opt(name, default):
    return ARGS[ARGS.index(name) + 1] if name in ARGS else default


BIN = opt("--bin", "./target/release/sphview")
QUICK = "--quick" in ARGS
ONLY = opt("--only", "")

ROBUST = ["scheme.preset=robust"]
SCHEMES = [
    ("robust (Morris-Monaghan)", ROBUST),
    ("robust, Morris-Monaghan on the viscosity too", ROBUST + ["scheme.switch_viscosity=true"]),
    ("robust, Cullen-Dehnen", ROBUST + ["scheme.switch_kind=cullen-dehnen"]),
    ("robust, Cullen-Dehnen on the viscosity too",
     ROBUST + ["scheme.switch_kind=cullen-dehnen", "scheme.switch_viscosity=true"]),
]
PICK = [ARGS[i + 1] for i, a in enumerate(ARGS) if a == "--scheme"]
if PICK:
    SCHEMES = [s for s in SCHEMES if any(p in s[0] for p in PICK)]

RUNS = [
    ("cases/air-air.toml", 400), ("cases/air-air.toml", 800),
    ("cases/air-air.toml", 1600), ("cases/air-air.toml", 3200),
    ("cases/hard/strong-blast.toml", 400), ("cases/hard/leblanc.toml", None),
    ("cases/hard/sedov-square.toml", 50), ("cases/hard/sedov-square.toml", 100),
    ("cases/chamber-air-air.toml", 25), ("cases/chamber-air-air.toml", 50),
]
if QUICK:
    RUNS = [("cases/air-air.toml", 400), ("cases/hard/sedov-square.toml", 25),
            ("cases/chamber-air-air.toml", 25)]
RUNS = [r for r in RUNS if ONLY in f"{r[0]}:{r[1]}"]


def run(case, res, over):
    """One headless run on one thread: its summary and wall time."""
    s, wall, _ = sphrun.run(BIN, case, res, over, extra=["--threads", "1"], prefix="sphview-switch-")
    return s, wall


def cells(s):
    """The table's cells of one summary: errors, offsets, and the extra figures."""
    if s["status"] != "finished":
        b = s.get("blow_up") or {}
        return [f"{s['status']} at t = {b.get('t', float('nan')):.3g}", "", ""]
    if s.get("sedov_errors"):
        d = s["sedov_errors"]
        shock = d["shock_spacings"]
        return [f"{d['disc_scaled']['rho']:.3e} (disc, scaled)",
                "n/a" if shock is None else f"shock {shock:+.2f}",
                f"peak {d['rho_peak']:.2f} of {d['rho_peak_exact']:.2f}; "
                f"thermal in R/2 {d['core_thermal'] / d['core_thermal_exact']:.2f} x exact"]
    if s.get("errors"):
        e = s["errors"]
        rho = dict((f, n) for f, n in e["absolute"])["rho"]
        waves = ", ".join(f"{name} {d:+.2f}" for name, d in e["shocks"])
        contact = e.get("contact")
        if contact is not None:
            waves += f", contact {contact:+.2f}"
        return [f"{rho['l1']:.3e}", waves, f"Linf {rho['linf']:.3e}"]
    g = s.get("grid_errors")
    if g:
        a = g["axis"]
        return [f"{a['rho']:.3e} / {a['p']:.3e} / {a['e']:.3e} (+x, rho/p/e)", "", ""]
    return ["no reference", "", ""]


def main():
    print("| case | per unit | scheme | L1 rho | shock, contact (spacings) | more | wall s |")
    print("|---|---|---|---|---|---|---|")
    for case, res in RUNS:
        name = os.path.basename(case)[:-5]
        for label, over in SCHEMES:
            s, wall = run(case, res, over)
            c = cells(s)
            res_s = str(res) if res is not None else "as written"
            print(f"| {name} | {res_s} | {label} | {c[0]} | {c[1]} | {c[2]} | {wall:.1f} |")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
