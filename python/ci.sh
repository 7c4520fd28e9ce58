#!/usr/bin/env bash
# CI for the Python binding: build the abi3 wheel with maturin (release), install that wheel
# into a fresh venv with Gymnasium, NumPy, pytest, mypy and moviepy (for RecordVideo; no
# torch, no SB3), type-check and run the typed example, and run the tests on it; then the
# same wheel and tests under the lowest Python that pyproject.toml claims (3.9), if this
# machine has one. The wheel is written outside the tree (a temp dir), so it never reaches git.
#
#   python/ci.sh                          # from anywhere; uses python3 on PATH
#   PEGRL_CI_VENV=/tmp/v python/ci.sh     # keep the venvs and the wheel there (default: a temp dir, removed)
#
# The tests that compare with the CLI (`pegrl run`, `pegrl compare`) use
# target/release/pegrl, built here (nothing to do after .ci/run's `cargo test --release`).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
cd "$root"

work="${PEGRL_CI_VENV:-}"
if [[ -z "$work" ]]; then
    work="$(mktemp -d)"
    trap 'rm -rf "$work"' EXIT
fi
mkdir -p "$work"
total=0
phase() { # phase NAME: print the seconds since the last phase
    echo "python/ci.sh: $1: ${SECONDS}s"
    total=$((total + SECONDS))
    SECONDS=0
}

SECONDS=0
python3 -m venv --clear "$work/venv"
py="$work/venv/bin/python"
"$py" -m pip install -q --upgrade pip
"$py" -m pip install -q maturin gymnasium numpy pytest mypy moviepy
phase "fresh venv with maturin gymnasium numpy pytest mypy moviepy"

rm -rf "$work/wheels"
# --release and abi3 (pyo3's abi3-py39): one cp39-abi3 wheel for every CPython >= 3.9. It
# reuses target/release of `cargo test --release`: only pyo3 and the binding compile.
"$work/venv/bin/maturin" build --release --quiet -m "$here/Cargo.toml" -o "$work/wheels"
wheel="$(ls "$work"/wheels/pegrl-*-cp39-abi3-*.whl)"
"$py" -m pip install -q "$wheel"
phase "maturin build --release ($(basename "$wheel")) and pip install of it"

cargo build --release --quiet --bin pegrl
phase "cargo build --release --bin pegrl"

# mypy from the examples' folder: `import pegrl` is the installed wheel (py.typed, _core.pyi).
# One cache for both runs (in $work: the tree stays clean): the second reuses numpy's and
# gymnasium's analysis.
mypy=("$work/venv/bin/mypy" --strict --cache-dir "$work/mypy-cache")
(cd "$here/examples" && "${mypy[@]}" typed_user.py && "${mypy[@]}" -p pegrl && "$py" typed_user.py)
phase "mypy --strict (typed_user.py, the installed package) and typed_user.py"

# Run from the tests' folder so `import pegrl` is the installed package, not ./python/pegrl.
(cd "$here/tests" && "$py" -m pytest -q -p no:cacheprovider .)
phase "pytest (Python $("$py" -c 'import platform; print(platform.python_version())'))"

# The lowest claimed version, if installed: on PATH, or pyenv's.
lowest=""
for candidate in python3.9 $(ls -d "${PYENV_ROOT:-$HOME/.pyenv}"/versions/3.9*/bin/python3.9 2>/dev/null || true); do
    if "$candidate" -c 'import sys; assert sys.version_info[:2] == (3, 9)' >/dev/null 2>&1; then
        lowest="$candidate"
        break
    fi
done
if [[ -n "$lowest" ]]; then
    "$lowest" -m venv --clear "$work/venv39"
    py39="$work/venv39/bin/python"
    "$py39" -m pip install -q --upgrade pip
    # tomli: the tests read TOML with tomllib, which Python 3.9 lacks.
    "$py39" -m pip install -q "$wheel" pytest tomli
    (cd "$here/tests" && "$py39" -m pytest -q -p no:cacheprovider .)
    phase "the same wheel and tests under Python $("$py39" -c 'import platform; print(platform.python_version())') (the lowest claimed)"
else
    echo "python/ci.sh: no Python 3.9 on this machine: the lowest claimed version (requires-python >= 3.9) is not tested"
fi
# The MuJoCo cross-check (python/crosscheck/, issue 28) on 200 poses, in its own venv with the
# pinned mujoco: the static force law and Whitney's depth must hold in both engines (--check);
# the agreement fractions are printed. Its results go to $work, never to results/.
python3 -m venv --clear "$work/venv-mujoco"
"$work/venv-mujoco/bin/python" -m pip install -q --upgrade pip
"$work/venv-mujoco/bin/python" -m pip install -q -r "$here/crosscheck/requirements.txt"
"$work/venv-mujoco/bin/python" "$here/crosscheck/crosscheck.py" --pegrl target/release/pegrl \
    --poses 200 --bench-poses 32 --out "$work/crosscheck" --no-figure --check | sed -n '/^| all /p'
phase "MuJoCo cross-check on 200 poses (mujoco $("$work/venv-mujoco/bin/python" -c 'import mujoco; print(mujoco.__version__)'))"

echo "python/ci.sh: total ${total}s"
