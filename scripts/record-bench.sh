#!/usr/bin/env bash
# Runs a benchmark (or an experiment) of the release build and saves its output as a record of
# the performance table (docs/performance.md, written by `skillgraph bench table`):
#   scripts/record-bench.sh RECORD COMMAND [ARGS…]      e.g. scripts/record-bench.sh sim bench sim
# runs `skillgraph COMMAND ARGS…`, shows its output, and writes
# docs/performance/records/RECORD.txt: `# command:`, `# date:`, `# machine:` and `# load …:`
# lines, then the output. SKILLGRAPH_BIN picks the binary (default target/release/skillgraph, built if missing).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "$#" -lt 2 ]; then
  echo "usage: scripts/record-bench.sh RECORD COMMAND [ARGS…]" >&2
  exit 2
fi
record="$1"
shift
case "$record" in
  *[!a-z0-9_-]*|'') echo "record name: lower-case letters, digits, - and _ only" >&2; exit 2 ;;
esac
bin="${SKILLGRAPH_BIN:-target/release/skillgraph}"
[ -x "$bin" ] || cargo build --release --bin skillgraph
cpu="$(lscpu 2>/dev/null | sed -n 's/^Model name: *//p' | head -n 1)"
out="docs/performance/records/$record.txt"
tmp="$(mktemp)"
trap 'rm -f "$tmp"' EXIT
{
  echo "# command: skillgraph $*"
  echo "# date: $(date -u +%F)"
  echo "# machine: $(nproc) cores${cpu:+, $cpu}"
  echo "# load before the run (1, 5, 15 min): $(cut -d ' ' -f 1-3 /proc/loadavg)"
} > "$tmp"
"$bin" "$@" 2>&1 | tee -a "$tmp"
mv "$tmp" "$out"
trap - EXIT
echo "wrote $out"
