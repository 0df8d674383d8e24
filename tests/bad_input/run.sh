#!/usr/bin/env bash
# The bad-input table: every row of cases.tsv runs nimbus on one hostile
# input and must end with the expected exit status and a message fragment on
# stderr, within a time limit and an address-space limit (so a hang, a crash
# or an unreported out-of-memory condition fails the row).
# Usage: run.sh NIMBUS OUTDIR   (cases.tsv and files/ beside this script)
set -u
nimbus=$(realpath "$1")
out=$(realpath -m "$2")
here=$(cd "$(dirname "$0")" && pwd)
files=$here/files
rm -rf "$out" && mkdir -p "$out"
# Inputs that cannot live in git: a FIFO.
mkfifo "$out/fifo.json"
failures=0 rows=0
while IFS=$'\t' read -r name status fragment args; do
  case "$name" in ''|'#'*) continue ;; esac
  rows=$((rows + 1))
  args=${args//@F/$files}
  args=${args//@O/$out}
  # shellcheck disable=SC2086
  ( ulimit -v 8000000; cd "$files" && exec timeout -k 5 60 "$nimbus" $args ) >"$out/$name.stdout" 2>"$out/$name.stderr" </dev/null
  got=$?
  why=""
  if [ "$got" = 124 ] || [ "$got" = 137 ]; then why="hung (killed after 60 s)"
  elif [ "$got" -ge 128 ]; then why="crashed (signal $((got - 128)))"
  elif [ "$got" != "$status" ]; then why="exit status $got, expected $status"
  elif [ "$fragment" != - ] && ! grep -qF -- "$fragment" "$out/$name.stderr"; then why="stderr lacks '$fragment'"
  fi
  if [ -n "$why" ]; then
    failures=$((failures + 1))
    echo "FAIL $name: $why"
    sed 's/^/    /' "$out/$name.stderr" | tail -5
  else
    echo "ok   $name"
  fi
done < "$here/cases.tsv"
# Output that loses nothing: with every write past 8 KB failing (EFBIG, as
# on a full disk), the render fails, says so, and leaves the earlier file
# as it was, with no temporary file beside it.
rows=$((rows + 1))
echo "earlier image" > "$out/kept.png"
( trap '' XFSZ; ulimit -f 8; exec "$nimbus" render --size 512x288 -q --threads 2 --out "$out/kept.png" ) \
  >"$out/disk-full.stdout" 2>"$out/disk-full.stderr"
got=$?
if [ "$got" != 1 ] || ! grep -q "kept.png" "$out/disk-full.stderr" || [ "$(cat "$out/kept.png")" != "earlier image" ] ||
   ls -a "$out" | grep -q "partial"; then
  failures=$((failures + 1))
  echo "FAIL disk-full: exit $got, the earlier file or no temporary file was not kept"
  sed 's/^/    /' "$out/disk-full.stderr" | tail -5
else
  echo "ok   disk-full"
fi

echo "$rows rows, $failures failed"
[ "$failures" = 0 ]
