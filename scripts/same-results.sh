#!/usr/bin/env bash
# Do two sphview binaries give the same results? Runs five cases headless with each and
# compares profiles.csv byte for byte and summary.json with its timings removed (wall and CPU time,
# rates, threads, the grid reference's cost). Exit 0 when all five agree.
# Usage: scripts/same-results.sh BINARY_A BINARY_B [OUT_DIR]
set -euo pipefail
a=$1; b=$2; out=${3:-$(mktemp -d)}
mkdir -p "$out"
cases=(
  "air-air|cases/air-air.toml"
  "liquid-gas|cases/liquid-gas.toml"
  "chamber-25|cases/chamber-air-air.toml|resolution.per_unit_length=25"
  "water-air-within|cases/hard/water-air.toml|scheme.mass_flux_between_phases=false"
  "sedov-50|cases/hard/sedov.toml|resolution.per_unit_length=50"
)
strip() {
  python3 - "$1" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
for k in ("wall_s", "cpu_s", "particle_steps_per_s", "pair_interactions_per_s", "threads", "grid_reference"):
    s.pop(k, None)
print(json.dumps(s, indent=1, sort_keys=True))
PY
}
status=0
for entry in "${cases[@]}"; do
  IFS='|' read -r name file set <<<"$entry"
  args=(--headless --case "$file")
  [ -n "${set:-}" ] && args+=(--set "$set")
  for side in a b; do
    bin=${!side}
    rm -rf "$out/$name-$side"
    "$bin" "${args[@]}" --out "$out/$name-$side" >"$out/$name-$side.log" 2>&1 || true
  done
  if cmp -s "$out/$name-a/profiles.csv" "$out/$name-b/profiles.csv" &&
     cmp -s <(strip "$out/$name-a/summary.json") <(strip "$out/$name-b/summary.json"); then
    echo "same:    $name"
  else
    echo "DIFFERS: $name (see $out/$name-a and $out/$name-b)"
    status=1
  fi
  unset set
done
exit $status
