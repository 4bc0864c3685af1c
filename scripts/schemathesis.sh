#!/usr/bin/env bash
# HTTP contract check: starts `skillgraph serve` on a free port with a temporary data directory,
# waits for /readyz, runs schemathesis (3.x or 4.x) against the served openapi.yaml with the
# operator token (every documented check: no 5xx, status codes, content types, headers and bodies
# conform to the document), then stops the server. Needs `schemathesis` on PATH.
# SCHEMATHESIS_EXAMPLES sets the examples per operation (default 50); the seed is fixed so a run is
# reproducible. Invalid (negative) inputs are generated too and must get a documented 4xx, never a
# 5xx; only the `negative_data_rejection` check is skipped: it reports cases whose invalid value
# serialises to a valid query string (`offset: [0]` is sent as `offset=0`), which no server can
# tell apart from the valid request.
set -euo pipefail
cd "$(dirname "$0")/.."

examples="${SCHEMATHESIS_EXAMPLES:-50}"
# `--workspace`: the features of `cargo test --workspace`, so the binary it built is reused.
cargo build --quiet --workspace --bin skillgraph
bin="${CARGO_TARGET_DIR:-$PWD/target}/debug/skillgraph"
data="$(mktemp -d)"
stdout="$data/server.stdout"
pid=""
cleanup() {
  if [ -n "$pid" ]; then
    kill -TERM "$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || true
  fi
  rm -rf "$data"
}
trap cleanup EXIT

# The default architecture trained for a few iterations: the server is ready in seconds, and
# training requests the run sends finish quickly. Reads are closed to anonymous callers so the
# check that declared authentication is enforced applies to every /v1 route.
"$bin" serve --listen 127.0.0.1:0 --data-dir "$data" \
  --set 'graph.retrain="off"' --set graph.train.iterations=5 --set 'log.filter="warn"' \
  --set auth.anonymous_reads=false --set jobs.workers=0 >"$stdout" &
pid=$!

base=""
for _ in $(seq 1 600); do
  base="$(sed -n 's/^listening on //p' "$stdout")"
  [ -n "$base" ] && break
  kill -0 "$pid" 2>/dev/null || { echo "schemathesis.sh: the server exited" >&2; exit 1; }
  sleep 0.1
done
[ -n "$base" ] || { echo "schemathesis.sh: the server did not report its address" >&2; exit 1; }

ready() {
  python3 - "$1" <<'PY'
import sys, urllib.request
try:
    sys.exit(0 if urllib.request.urlopen(sys.argv[1] + "/readyz", timeout=2).status == 200 else 1)
except Exception:
    sys.exit(1)
PY
}
for _ in $(seq 1 600); do
  ready "$base" && break
  kill -0 "$pid" 2>/dev/null || { echo "schemathesis.sh: the server exited" >&2; exit 1; }
  sleep 0.5
done
ready "$base" || { echo "schemathesis.sh: $base/readyz never answered 200" >&2; exit 1; }

token="$(cat "$data/operator.token")"
version="$(schemathesis --version 2>&1 | grep -Eo '[0-9]+\.[0-9]+' | head -n1)"
case "$version" in
  3.*)
    args=(--experimental=openapi-3.1 --base-url "$base" --checks all --data-generation-method all
          --hypothesis-max-examples "$examples" --hypothesis-deadline 60000
          --hypothesis-suppress-health-check all --validate-schema true --hypothesis-seed 7 --exclude-checks negative_data_rejection) ;;
  *)
    args=(--url "$base" --checks all --mode all --max-examples "$examples" --suppress-health-check all --seed 7 --exclude-checks negative_data_rejection) ;;
esac
echo "schemathesis $version against $base"
schemathesis run "$base/openapi.yaml" "${args[@]}" -H "Authorization: Bearer $token"
