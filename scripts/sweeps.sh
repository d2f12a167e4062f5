#!/usr/bin/env bash
# The README's error surfaces: alpha_rho x beta_rho on the air-air and liquid-gas tubes and
# alpha_e x beta_e on air-air, each 11 x 5 runs at the case's resolution, with `sphview sweep`.
# Their heat maps and tables are copied to assets/sweep/. Usage: scripts/sweeps.sh [JOBS]
set -euo pipefail
cd "$(dirname "$0")/.."
jobs="${1:-2}"
bin=target/release/sphview
[ -x "$bin" ] || cargo build --release
out=runs/surfaces
mkdir -p assets/sweep
run() {
  local name=$1 case=$2 a=$3 b=$4
  shift 4
  "$bin" sweep --case "$case" --vary "$a" --vary "$b" --jobs "$jobs" --out "$out/$name" "$@"
  local x=${a%%=*} y=${b%%=*}
  cp "$out/$name/heat-l1-$x-$y.svg" "assets/sweep/$name-l1.svg"
  cp "$out/$name/sweep.csv" "assets/sweep/$name.csv"
  cp "$out/$name/best.toml" "assets/sweep/$name-best.toml"
}
run air-air-rho cases/air-air.toml alpha_rho=0:1:11 beta_rho=0:2:5
run liquid-gas-rho cases/liquid-gas.toml alpha_rho=0:1:11 beta_rho=0:2:5
run air-air-e cases/air-air.toml alpha_e=0:1:11 beta_e=0:2:5
