#!/usr/bin/env bash
# The Python package (docs/python.md): builds the wheel of crates/py + python/ in a venv with the
# pinned toolchain of python/requirements-ci.txt (dev profile: it reuses what `cargo test`
# built), installs it, and runs pytest over python/tests against the `skillgraph` binary.
set -euo pipefail
cd "$(dirname "$0")/.."

venv=.ci/python-venv
.ci/venv.sh "$venv" python/requirements-ci.txt

[ -x target/debug/skillgraph ] || cargo build --bin skillgraph
rm -rf target/wheels/python
(cd python && "../$venv/bin/maturin" build --quiet --profile dev --out ../target/wheels/python)
"$venv/bin/pip" install --quiet --disable-pip-version-check --force-reinstall --no-deps \
  target/wheels/python/skillgraph-*.whl

# From outside python/, so the tests import the installed wheel rather than the source tree.
SKILLGRAPH_BIN="$PWD/target/debug/skillgraph" "$venv/bin/python" -m pytest -q \
  --rootdir python -c python/pyproject.toml python/tests
