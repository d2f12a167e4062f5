#!/usr/bin/env bash
# Screenshot of the terminal UI for the README: runs sphview in tmux, captures the screen with
# its colours, renders it in headless Chromium. Needs tmux, chromium and python3 (Debian:
# apt-get install tmux chromium fonts-dejavu-core).
# Usage: scripts/screenshot-tui.sh OUT.png SECONDS [sphview args...]
set -euo pipefail
out=$1; wait=$2; shift 2
cd "$(dirname "$0")/.."
session=sphview-shot-$$
tmux new-session -d -s "$session" -x 160 -y 48 "./target/release/sphview $*; sleep 5"
sleep "$wait"
tmp=$(mktemp -d)
tmux capture-pane -e -p -t "$session" > "$tmp/screen.ansi"
tmux send-keys -t "$session" q
python3 scripts/ansi2html.py < "$tmp/screen.ansi" > "$tmp/screen.html"
chromium --headless --no-sandbox --disable-gpu --disable-background-networking --disable-component-update \
  --disable-sync --no-first-run --user-data-dir="$tmp/profile" --hide-scrollbars \
  --window-size=1320,880 --screenshot="$out" "file://$tmp/screen.html" >/dev/null 2>&1
echo "wrote $out"
