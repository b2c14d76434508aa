#!/usr/bin/env bash
# `geneatlas ingest` under `mpirun --oversubscribe -n 3` (rank 0 and two workers) stores
# exactly what `--jobs 1` stores for the same images: images, statuses, reasons, fits, count
# blobs at every level, query summaries, byte for byte (timings and ids aside: the order of
# commits differs; the fit record keeps its own timings_ms). A re-run skips everything. Usage: mpi_same_answers.sh GENEATLAS MPIEXEC DIR
set -euo pipefail
exe=$1 mpiexec=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
# Small phantoms (6.6 µm per pixel: a quarter of the demo's pixels) and a damaged file.
"$exe" phantom library --section 6 --genes 3 --pixel-size 6.6 --out "$work/images" 2> /dev/null
echo "not an image" > "$work/images/Broken_x.png"
printf 'Broken_x.png,Broken,6,,,\n' >> "$work/images/manifest.csv"

ingest=(ingest --manifest "$work/images/manifest.csv" --pixel-size 6.6)
# Both runs exit 1, saying that the damaged file failed.
failed_one="ingest: 1 of the 4 images failed"
! "$exe" "${ingest[@]}" --db "$work/one.db" --jobs 1 > "$work/one.log" 2>&1
grep -q "$failed_one" "$work/one.log" || { cat "$work/one.log"; exit 1; }
! "$mpiexec" --oversubscribe -n 3 "$exe" "${ingest[@]}" --db "$work/mpi.db" > "$work/mpi.log" 2>&1
grep -q "$failed_one" "$work/mpi.log" || { cat "$work/mpi.log"; exit 1; }

dump() {
  sqlite3 "$1" "
    SELECT i.path, i.sha256, g.name, i.section, i.status, i.flags_json, json_remove(i.fit_json, '$.timings_ms'), quote(i.fit_error), i.error,
           i.width, i.height, i.pixel_size_um FROM images i JOIN genes g ON g.id = i.gene_id ORDER BY i.path;
    SELECT i.path, c.level, c.total_cells, hex(c.data) FROM counts c JOIN images i ON i.id = c.image_id
      ORDER BY i.path, c.level;
    SELECT i.path, s.kind, hex(s.data) FROM summaries s JOIN images i ON i.id = s.image_id ORDER BY i.path, s.kind;
    SELECT number, changes FROM sections ORDER BY number;"
}
dump "$work/one.db" > "$work/one.txt"
dump "$work/mpi.db" > "$work/mpi.txt"
if ! cmp -s "$work/one.txt" "$work/mpi.txt"; then
  echo "the databases differ:"; diff "$work/one.txt" "$work/mpi.txt" | cut -c1-300 | head -20; exit 1
fi
[ "$(sqlite3 "$work/mpi.db" 'PRAGMA integrity_check')" = ok ]
# The comparison means something: four images, six levels of counts for each counted one,
# and one failed with its reason.
[ "$(sqlite3 "$work/mpi.db" 'SELECT count(*) FROM images')" = 4 ]
[ "$(sqlite3 "$work/mpi.db" "SELECT count(*) FROM counts")" = \
  "$(sqlite3 "$work/mpi.db" "SELECT 6 * count(*) FROM images WHERE status != 'failed'")" ]
sqlite3 "$work/mpi.db" "SELECT error FROM images WHERE path LIKE '%Broken_x.png'" | grep -q .
# The workers sent each counted image's query summary with its counts: rank 0 computed none.
[ "$(sqlite3 "$work/mpi.db" "SELECT count(*) FROM summaries")" = \
  "$(sqlite3 "$work/mpi.db" "SELECT count(*) FROM images WHERE status != 'failed'")" ]
if grep -q "stored query summaries" "$work/mpi.log" "$work/one.log"; then echo "rank 0 computed summaries"; exit 1; fi
# Progress on rank 0 counted every image, and the summary is the plain run's.
grep -q '^\[4/4\]' "$work/mpi.log"
diff <(grep '^ingest:' "$work/one.log" | sed 's/ in .*//') <(grep '^ingest:' "$work/mpi.log" | sed 's/ in .*//')
# Resume: the same command again stores nothing new.
"$mpiexec" --oversubscribe -n 3 "$exe" "${ingest[@]}" --db "$work/mpi.db" > "$work/again.log" 2>&1
grep -q "4 already stored" "$work/again.log"
dump "$work/mpi.db" | cmp -s - "$work/mpi.txt"
echo "same answers: $(grep -c . "$work/one.txt") lines of images, counts and summaries"
