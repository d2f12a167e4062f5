#!/usr/bin/env python3
"""Runs every case of cases/hard (and the 2D liquid-gas chamber) headless at two resolutions,
with the scheme as written and with the offered fix where it fails, and prints the outcome
table of docs/hard-cases.md. A fixed time step is scaled with the spacing (one Courant number at both
resolutions). Usage: scripts/hard-cases.py [--quick]"""
import json
import subprocess
import tomllib
import sys
import tempfile
import time

BIN = "./target/release/sphview"
# (case, resolutions, extra overrides, label)
RUNS = [
    ("cases/hard/water-air.toml", [400, 800], [], "as written"),
    ("cases/hard/water-air.toml", [400, 800], ["time.dt=2e-8"], "dt 2e-8"),
    ("cases/hard/water-air.toml", [400, 800], ["scheme.mass_flux_between_phases=false"], "flux within phases"),
    ("cases/hard/liquid-gas-1e4.toml", [400, 800], [], "as written"),
    ("cases/hard/leblanc.toml", [50, 100], [], "as written"),
    ("cases/hard/one-two-three.toml", [200, 400], [], "as written"),
    ("cases/hard/strong-blast.toml", [400, 800], [], "as written"),
    ("cases/hard/sedov.toml", [50, 100], [], "as written"),
    ("cases/hard/sedov.toml", [50, 100], ["scheme.alpha_e=0.5", "scheme.beta_e=1.0"], "conductivity 0.5/1.0"),
    ("cases/chamber-liquid-gas.toml", [25, 50], [], "as written"),
    ("cases/chamber-liquid-gas.toml", [25, 50], ["scheme.mass_flux_between_phases=false"], "flux within phases"),
]
if "--quick" in sys.argv:
    RUNS = [(c, r[:1], o, l) for c, r, o, l in RUNS]

# Rows of the Sedov table printed after the main one.
SEDOV = []

print("| case | scheme | per unit | outcome | L1 rho | L1 p | shock (spacings) | wall s |")
print("|---|---|---|---|---|---|---|---|")
for case, resolutions, over, label in RUNS:
    for res in resolutions:
        out = tempfile.mkdtemp(prefix="sphview-hard-")
        args = [BIN, "--headless", "--quiet", "--case", case, "--out", out,
                "--set", f"resolution.per_unit_length={res}"]
        with open(case, "rb") as f:
            spec = tomllib.load(f)
        # A fixed step shrinks with the spacing, so both resolutions run at one Courant number.
        dt = spec["time"].get("dt")
        if dt is not None and not any(o.startswith("time.dt=") for o in over):
            base = spec["resolution"]["per_unit_length"]
            args += ["--set", f"time.dt={dt * base / res:g}"]
        for o in over:
            if o.startswith("time.dt="):
                o = f"time.dt={float(o.split('=')[1]) * resolutions[0] / res:g}"
            args += ["--set", o]
        t0 = time.time()
        subprocess.run(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wall = time.time() - t0
        s = json.load(open(f"{out}/summary.json"))
        if s["status"] == "finished":
            outcome = f"finished, {s['steps']} steps"
        elif s["status"] == "blow-up":
            b = s["blow_up"]
            outcome = f"stopped at step {b['step']} (t = {b['t']:.3g}): {b['phase']} particle, {b['what'].split(':')[0]}"
        else:
            outcome = s["status"]
        e = s.get("errors")
        # Multiphase cases are judged scaled by each field's maximum (abs / scaled = the scale).
        scaled = False
        if e:
            a = [n["l1"] for f, n in e["absolute"] if f == "rho"][0]
            sc = [n["l1"] for f, n in e["scaled"] if f == "rho"][0]
            scaled = sc > 0 and a / sc > 10
        def l1(field):
            if not e:
                return "n/a"
            table = e["scaled"] if scaled else e["absolute"]
            v = [n["l1"] for f, n in table if f == field]
            return f"{v[0]:.2e}" + (" (scaled)" if scaled else "") if v else "n/a"
        shocks = ", ".join(f"{d:+.1f}" for _, d in (e or {}).get("shocks", [])) or "n/a"
        sd = s.get("sedov_errors")
        if sd:
            # Against the Sedov solution: L1 over the disc r < 1.25 R, scaled by each field's
            # exact maximum, and the shock radius.
            def l1(field):
                return f"{sd['disc_scaled'][field]:.2e} (scaled)"
            shocks = f"{sd['shock_spacings']:+.1f}" if sd["shock_spacings"] is not None else "n/a"
            SEDOV.append((label, res, s, sd, wall))
        name = s["case"]
        print(f"| {name} | {label} | {res} | {outcome} | {l1('rho')} | {l1('p')} | {shocks} | {wall:.1f} |")
        sys.stdout.flush()

if SEDOV:
    print()
    print("Sedov blast, over the disc r < 1.25 R: L1 absolute / scaled by the exact maximum; the")
    print("shock radius where the ring-mean density falls through half its peak; the thermal")
    print("energy of the particles within R/2 (of E = 1).")
    print()
    print("| scheme | per unit | steps | L1 rho | L1 \\|u\\| | L1 p | shock radius (exact) | spacings | density peak (exact) | thermal within R/2 (exact) | energy drift | wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for label, res, s, sd, wall in SEDOV:
        a, sc = sd["disc"], sd["disc_scaled"]
        l1 = [f"{a[f]:.3g} / {sc[f]:.3g}" for f in ("rho", "u", "p")]
        r = f"{sd['shock_radius']:.4f}" if sd["shock_radius"] is not None else "n/a"
        d = f"{sd['shock_spacings']:+.2f}" if sd["shock_spacings"] is not None else "n/a"
        drift = s["conservation_drift"]["energy"]
        print(f"| {label} | {res} | {s['steps']} | {l1[0]} | {l1[1]} | {l1[2]} | {r} ({sd['shock_radius_exact']:.4f}) | {d} | {sd['rho_peak']:.2f} ({sd['rho_peak_exact']:.0f}) | {sd['core_thermal']:.3f} ({sd['core_thermal_exact']:.3f}) | {drift:+.1e} | {wall:.1f} |")
