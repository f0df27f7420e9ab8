#!/usr/bin/env bash
# README command (1): set up, build, start the daemon with its embedded defaults, and run
# the demo splash job end to end over REST: submit, wait (progress bar), fetch the HDF5
# result and the fitted summary, print the summary, stop the daemon.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${SALTUS_BUILD_DIR:-$root/build}"
bash "$root/scripts/setup.sh"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j "$(nproc)" --target saltus
saltus="$build/cli/saltus"
data="${SALTUS_DEMO_DATA:-$root/saltus-data}"
out="${SALTUS_DEMO_OUT:-$root/demo-out}"
mkdir -p "$out"

log="$out/daemon.log"
"$saltus" serve --port 0 --data "$data" >"$log" 2>&1 &
daemon=$!
trap 'kill -TERM $daemon 2>/dev/null; wait $daemon 2>/dev/null || true' EXIT
url=""
for _ in $(seq 1 100); do
  url=$(sed -n 's/^saltus serve: listening on \(http:[^ ]*\).*/\1/p' "$log" | head -n 1)
  [ -n "$url" ] && break
  sleep 0.1
done
[ -n "$url" ] || { echo "demo: the daemon did not start; see $log" >&2; exit 1; }
echo "demo: daemon at $url (data in $data)"

id=$("$saltus" submit "$root/examples/demo_splash.json" --server "$url")
echo "demo: submitted the reference splash as job $id"
"$saltus" wait "$id" --server "$url"
"$saltus" fetch "$id" --server "$url" --out "$out"
echo "demo: result and summary in $out"
cat "$out/$id.summary.json"
