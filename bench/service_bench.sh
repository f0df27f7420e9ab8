#!/usr/bin/env bash
# Status-poll throughput and latency of `saltus serve` with wrk, while two jobs run.
#
#   bash bench/service_bench.sh [BUILD_DIR] [DURATION_S]
#
# Starts a daemon on a free port with a fresh data folder and two workers, submits two jobs
# that keep both workers busy (see SALTUS_BENCH_CHILD below), then runs
#   wrk -t2 -c16 -d${DURATION}s --latency http://127.0.0.1:PORT/v1/jobs/ID
# on one job's status. Prints wrk's report and the command; nothing is left behind.
set -euo pipefail
build=${1:-build-server}
duration=${2:-10}
saltus=$(cd "$build" && pwd)/cli/saltus
[ -x "$saltus" ] || { echo "no saltus executable in $build/cli" >&2; exit 2; }
command -v wrk > /dev/null || { echo "wrk is not installed" >&2; exit 2; }
work=$(mktemp -d)
trap 'kill "$daemon" 2> /dev/null || true; wait "$daemon" 2> /dev/null || true; rm -rf "$work"' EXIT

# SALTUS_BENCH_CHILD picks the jobs: solver (default: the real `saltus run` of
# SALTUS_BENCH_CONFIG), busy (a stand-in that burns one core per job, like a run on this
# 2-core box), idle (a stand-in that sleeps: the HTTP path alone).
child=${SALTUS_BENCH_CHILD:-solver}
config=${SALTUS_BENCH_CONFIG:-'{"scene":"splash"}'}
case "$child" in
  busy) printf '#!/bin/sh\ntrap "exit 3" TERM\nwhile :; do :; done\n' > "$work/child.sh" ;;
  idle) printf '#!/bin/sh\ntrap "exit 3" TERM\nwhile :; do sleep 0.2 & wait $!; done\n' > "$work/child.sh" ;;
  solver) ;;
  *) echo "SALTUS_BENCH_CHILD must be solver, busy or idle" >&2; exit 2 ;;
esac
if [ "$child" != solver ]; then
  export SALTUS_WORKER_COMMAND="/bin/sh $work/child.sh"
  config='{"scene":"collision"}'
fi
"$saltus" serve --port 0 --data "$work/data" --workers 2 --log-level warn > "$work/serve.log" 2>&1 &
daemon=$!
for _ in $(seq 100); do grep -q "listening on" "$work/serve.log" && break; sleep 0.1; done
port=$(sed -n 's/.*listening on http:\/\/127.0.0.1:\([0-9]*\).*/\1/p' "$work/serve.log" | head -n 1)
[ -n "$port" ] || { cat "$work/serve.log"; exit 1; }
url=http://127.0.0.1:$port
id1=$(curl -sf -X POST "$url/v1/jobs" -d "$config" | sed -n 's/.*"id":"\(j_[0-9a-f]*\)".*/\1/p')
id2=$(curl -sf -X POST "$url/v1/jobs" -d "$config" | sed -n 's/.*"id":"\(j_[0-9a-f]*\)".*/\1/p')
sleep 1
echo "jobs: $id1 $(curl -s "$url/v1/jobs/$id1" | sed -n 's/.*"state":"\([a-z]*\)".*/\1/p'), $id2 $(curl -s "$url/v1/jobs/$id2" | sed -n 's/.*"state":"\([a-z]*\)".*/\1/p')"
echo "command: wrk -t2 -c16 -d${duration}s --latency $url/v1/jobs/$id1"
wrk -t2 -c16 -d"${duration}s" --latency "$url/v1/jobs/$id1"
# The same polls as a client that keeps its ETag: mostly 304 without a body.
etag=$(curl -si "$url/v1/jobs/$id1" | sed -n 's/^ETag: \(.*\)\r$/\1/p')
echo "command: wrk -t2 -c16 -d${duration}s --latency -H 'If-None-Match: $etag' $url/v1/jobs/$id1"
wrk -t2 -c16 -d"${duration}s" --latency -H "If-None-Match: $etag" "$url/v1/jobs/$id1"
echo "child: $child, config: $config"
echo "jobs after: $(curl -s "$url/v1/jobs/$id1" | sed -n 's/.*"state":"\([a-z]*\)".*/\1/p'), $(curl -s "$url/v1/jobs/$id2" | sed -n 's/.*"state":"\([a-z]*\)".*/\1/p')"
