#!/usr/bin/env bash
# pegrl's contact query against MuJoCo's mj_collision, side by side (examples/bench_mujoco.rs),
# on the pose sets of results/crosscheck/ and the default scene of `pegrl scene`.
#
#   PYTHON=/path/to/venv/bin/python python/crosscheck/bench.sh [--rounds N]
#
# PYTHON is a Python with mujoco installed (python/crosscheck/requirements.txt); its package
# ships libmujoco.so, which the benchmark loads.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$(dirname "$here")")"
cd "$root"
py="${PYTHON:-python3}"
lib="$("$py" -c 'import glob, os, mujoco; print(sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))[0])')"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cargo build --release --quiet --bin pegrl --example bench_mujoco
target/release/pegrl scene --mjcf "$work/scene.xml" >/dev/null
uptime
target/release/examples/bench_mujoco "$lib" "$work/scene.xml" \
    results/crosscheck/bench-two-point.csv results/crosscheck/bench-free.csv "$@"
uptime
