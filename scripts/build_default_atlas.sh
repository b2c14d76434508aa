#!/usr/bin/env bash
# Regenerates the default atlas set in data/atlas/ from the Allen CCFv3 2017 annotation
# (../shared/data/allen_ccf2017, or the folder given as $1) with the geneatlas binary in
# ${BUILD_DIR:-build}. Deterministic: the same inputs give the same bytes.
#
# Sagittal sections 1..11 (section_NN.json): section N (1 most lateral .. 11 nearest the
# midline) is the plane x = X_INDEX[N] of the 25 um volume; the midline is near x = 228.
# Sections 6-11 (within 1.3 mm of the midline, where CTXsp is absent) keep the fiber
# tracts as a region where they are at least 18 px (450 um) wide, unless that network does
# not fit the quad budget; sections 1-5 merge them.
#
# Coronal sections 101..125 (coronal_NNN.json): section 101 + i is the plane
# y = 446 - 18 i (450 um steps from the olfactory bulbs beside the frontal pole, y = 446,
# to the caudal cerebellum, y = 14; y grows toward anterior on this copy; further forward
# a plane is olfactory bulb alone, one region). They keep the fiber tracts where at least
# 18 px wide when that build meets the atlas goals, else merge them; where quads still
# invert, the merged build starts from a coarser control polygon (docs/atlas.md).
#
# SECTIONS="6 7 103" rebuilds only those.
set -euo pipefail
cd "$(dirname "$0")/.."
data=${1:-../shared/data/allen_ccf2017}
geneatlas=${BUILD_DIR:-build}/geneatlas
x_index=(132 141 150 159 168 176 185 194 203 212 220)
mkdir -p data/atlas
build() {
  "$geneatlas" atlas build --volume "$data/annotation_25.nrrd" --ontology "$data/structures.json" \
    --section "$n" --out "$out" ${GENEATLAS_ATLAS_FLAGS:-} "$@"
}
# Whether the atlas file $1 meets the Dice goals with no inverted quad (docs/atlas.md).
meets_goals() {
  python3 -c 'import json, sys
q = json.load(open(sys.argv[1]))["metadata"]["quality"]
ok = q["mean_dice"] >= 0.95 and q["min_dice_large_regions"] >= 0.85 and q["inverted_quads_up_to_level_6"] == 0
sys.exit(0 if ok else 1)' "$1"
}
has_inversions() {
  python3 -c 'import json, sys
sys.exit(0 if json.load(open(sys.argv[1]))["metadata"]["quality"]["inverted_quads_up_to_level_6"] > 0 else 1)' "$1"
}
for n in ${SECTIONS:-$(seq 1 11) $(seq 101 125)}; do
  if [ "$n" -le 11 ]; then
    out=$(printf "data/atlas/section_%02d.json" "$n")
    plane=(--plane sagittal --index "${x_index[$((n - 1))]}")
    if [ "$n" -le 5 ]; then
      build "${plane[@]}" --wide-only ""
    else
      build "${plane[@]}" --wide-only "fiber tracts" --min-width-px 18 || build "${plane[@]}" --wide-only ""
    fi
  else
    out=$(printf "data/atlas/coronal_%03d.json" "$n")
    plane=(--plane coronal --index $((446 - 18 * (n - 101))))
    merged=(--wide-only "")
    if ! { build "${plane[@]}" --wide-only "fiber tracts" --min-width-px 18 && meets_goals "$out"; }; then
      build "${plane[@]}" "${merged[@]}"
    fi
    # A coarser first control polygon where quads still invert (sections 103, 123).
    if has_inversions "$out"; then build "${plane[@]}" "${merged[@]}" --tolerance-um 60; fi
  fi
done
