#!/usr/bin/env bash
# Screenshot of the Rerun web viewer showing a recording, for the README. Needs the rerun CLI
# of the pinned version (pip install rerun-sdk==0.36.3), chromium and node with playwright-core
# (npm install playwright-core), which drives Debian's /usr/bin/chromium (software WebGL).
# Usage: scripts/screenshot-viewer.sh FILE.rrd OUT.png [WAIT_MS]
set -euo pipefail
rrd=$1; out=$2; wait=${3:-40000}
rerun --serve-web "$rrd" >/dev/null 2>&1 &
server=$!
trap 'kill $server 2>/dev/null' EXIT
sleep 5
node "$(dirname "$0")/viewer-shot.js" "http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy" "$out" "$wait"
echo "wrote $out"
