#!/usr/bin/env bash
# README command (1): set up, build, and run the main job end to end.
# Until the daemon's REST path is complete this runs `saltus run` on the default
# splash config and prints its summary.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${SALTUS_BUILD_DIR:-$root/build}"
bash "$root/scripts/setup.sh"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j "$(nproc)" --target saltus
out="${SALTUS_DEMO_OUT:-$root/demo-out}"
"$build/cli/saltus" run "$root/examples/splash.json" --out "$out"
cat "$out/summary.json"
