#!/usr/bin/env bash
# The project's one test command, for a machine with Rust, Python >= 3.9 and
# pip and nothing else of ours:
#
#   bash python/test.sh
#
# 1. cargo test --workspace (the core, the cross-crate tests, the binding's
#    Rust tests: those link libpython, as the interpreter they embed needs);
# 2. a fresh virtual environment in python/.venv with maturin, pytest, numpy
#    and mypy from PyPI;
# 3. the abi3 wheel built by maturin (release) and pip-installed into it;
# 4. pytest on python/tests, which also runs the README example
#    (python/examples/readme_example.py) and type-checks it with mypy --strict.
#
# PYTHON=python3.9 bash python/test.sh picks another interpreter (it is then
# also the one pyo3 links the Rust tests against).
#
# TETHER_EXTRAS=all bash python/test.sh also installs the wheel's optional
# extras (ray, gym, plot: see python/pyproject.toml) into the venv and sets
# TETHER_REQUIRE_EXTRAS=1, so their tests (and the headless-Chromium replay
# test) fail instead of skipping when something is missing. .ci/run does so.
set -euo pipefail

cd "$(dirname "$0")/.."
start=$SECONDS
step() { printf '\n=== %s  [%ds]\n' "$1" $((SECONDS - start)); }

PYTHON_GIVEN=${PYTHON:-}
PYTHON=${PYTHON:-python3}
VENV=python/.venv

# maturin sets this while it builds the extension; left set, it would stop
# the Rust test binaries from linking libpython.
unset PYO3_BUILD_EXTENSION_MODULE
if [[ -n $PYTHON_GIVEN ]]; then
    PYO3_PYTHON=$(command -v "$PYTHON")
    export PYO3_PYTHON
fi

step "cargo test --workspace"
cargo test --workspace

step "fresh virtual environment: $VENV ($("$PYTHON" --version))"
rm -rf "$VENV"
"$PYTHON" -m venv "$VENV"
PY="$PWD/$VENV/bin/python"
"$PY" -m pip install --quiet --disable-pip-version-check \
    "maturin>=1.9.4,<2" "pytest>=7" "numpy>=1.21" "mypy>=1.16"

step "maturin build --release, pip install the wheel"
wheels=$(mktemp -d)
trap 'rm -rf "$wheels"' EXIT
(cd python && "$PY" -m maturin build --release --interpreter "$PY" --out "$wheels")
wheel=$(echo "$wheels"/tether_physics-*.whl)
if [[ -n ${TETHER_EXTRAS:-} ]]; then
    step "pip install the wheel with extras [$TETHER_EXTRAS]"
    "$PY" -m pip install --quiet --disable-pip-version-check "tether-physics[$TETHER_EXTRAS] @ file://$wheel"
    export TETHER_REQUIRE_EXTRAS=1
else
    "$PY" -m pip install --quiet --disable-pip-version-check "$wheel"
fi

step "pytest python/tests"
"$PY" -m pytest python/tests -q

step "all tests passed in $((SECONDS - start)) s"
