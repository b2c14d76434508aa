#!/usr/bin/env bash
# `geneatlas serve` on the embedded atlas set: starts on a free port, answers the API and
# the page, and stops cleanly (exit 0) on SIGTERM.  usage: serve_cli_test.sh GENEATLAS
set -euo pipefail
geneatlas=$1
log=$(mktemp)
"$geneatlas" serve --port 0 2> "$log" &
pid=$!
trap 'kill "$pid" 2> /dev/null || true; rm -f "$log"' EXIT
for _ in $(seq 100); do
  grep -q "serving on" "$log" && break
  kill -0 "$pid" 2> /dev/null || { cat "$log"; echo "FAIL: serve exited early"; exit 1; }
  sleep 0.1
done
port=$(sed -n 's|.*serving on http://127.0.0.1:\([0-9]*\)/.*|\1|p' "$log")
[ -n "$port" ] || { cat "$log"; echo "FAIL: no port printed"; exit 1; }

get() {  # GET $1, print the response (headers and body)
  exec 3<> "/dev/tcp/127.0.0.1/$port"
  printf 'GET %s HTTP/1.0\r\nHost: localhost\r\n\r\n' "$1" >&3
  cat <&3
  exec 3<&-
}
get /api/health | grep -q '"status":"ok"' || { echo "FAIL: /api/health"; exit 1; }
get /api/sections | grep -q '"section":6' || { echo "FAIL: /api/sections has no section 6"; exit 1; }
get / | grep -q '<canvas' || { echo "FAIL: the page"; exit 1; }
get /../etc/passwd | head -1 | grep -q ' 400 ' || { echo "FAIL: traversal not refused"; exit 1; }

kill -TERM "$pid"
status=0
wait "$pid" || status=$?
[ "$status" -eq 0 ] || { cat "$log"; echo "FAIL: serve exited with $status after SIGTERM"; exit 1; }
echo "serve: started on port $port, answered, stopped on SIGTERM"
