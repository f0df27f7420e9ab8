#!/usr/bin/env bash
# Configures (warnings are errors), builds and runs the test suite with CTest.
#   bash scripts/test.sh                 default suite: labels "default" and "slow" (not "validation")
#   SALTUS_VALIDATION=1 bash scripts/test.sh   also the long physics validation runs
#   SALTUS_VALIDATION_GATE=0 ...               report a validation failure without failing
# The "container" label (image build and run, minutes) is not part of it: ctest -L container;
# nor is "slurm" (needs the cluster of scripts/slurm_local.sh): ctest -L slurm, as .ci/run does.
# Installs missing packages first (scripts/setup.sh, idempotent) unless SALTUS_SKIP_SETUP=1.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${SALTUS_BUILD_DIR:-$root/build}"
jobs="$(nproc)"

if [ "${SALTUS_SKIP_SETUP:-0}" != "1" ]; then bash "$root/scripts/setup.sh"; fi

start=$(date +%s)
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DSALTUS_WERROR=ON
cmake --build "$build" -j "$jobs"
cd "$build"
ctest --output-on-failure -j "$jobs" -LE 'validation|container|slurm' --timeout 600
if [ "${SALTUS_VALIDATION:-0}" = "1" ] && ctest -N -L validation | grep -q "Total Tests: [1-9]"; then
  if ! ctest --output-on-failure -j "$jobs" -L validation --timeout 1800; then
    if [ "${SALTUS_VALIDATION_GATE:-1}" = "1" ]; then exit 1; fi
    echo "scripts/test.sh: VALIDATION FAILED (reported, not gating: SALTUS_VALIDATION_GATE=0)"
  fi
fi
echo "scripts/test.sh: passed in $(( $(date +%s) - start )) s"
