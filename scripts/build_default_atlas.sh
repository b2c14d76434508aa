#!/usr/bin/env bash
# Regenerates the default atlas set data/atlas/section_NN.json from the Allen CCFv3 2017
# annotation (../shared/data/allen_ccf2017, or the folder given as $1) with the geneatlas
# binary in ${BUILD_DIR:-build}. Deterministic: the same inputs give the same bytes.
# Section N (1 most lateral .. 11 nearest the midline) is the sagittal plane x = X_INDEX[N]
# of the 25 um volume; the midline is near x = 228 (docs/atlas.md explains the choice).
set -euo pipefail
cd "$(dirname "$0")/.."
data=${1:-../shared/data/allen_ccf2017}
geneatlas=${BUILD_DIR:-build}/geneatlas
x_index=(132 141 150 159 168 176 185 194 203 212 220)
mkdir -p data/atlas
for n in $(seq 1 11); do
  x=${x_index[$((n - 1))]}
  out=$(printf "data/atlas/section_%02d.json" "$n")
  "$geneatlas" atlas build --volume "$data/annotation_25.nrrd" --ontology "$data/structures.json" \
    --x "$x" --section "$n" --out "$out" ${GENEATLAS_ATLAS_FLAGS:-}
done
