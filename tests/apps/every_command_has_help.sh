#!/usr/bin/env bash
# Every subcommand listed by `geneatlas --help` prints a usage line for --help.
set -euo pipefail
exe=$1
commands=$("$exe" --help | awk '/^Subcommands:/{on=1; next} on && NF {print $1}')
[ -n "$commands" ] || { echo "no subcommands listed"; exit 1; }
for c in $commands; do
  "$exe" "$c" --help | grep -q "Usage:" || { echo "geneatlas $c --help prints no usage"; exit 1; }
  echo "ok: $c"
done
