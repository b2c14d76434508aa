#!/usr/bin/env bash
# `geneatlas query` on the small demo database: the multi-resolution answer equals the
# exhaustive one for every target kind and norm, --json has the contract keys, --level
# compares coarser quads, and bad input fails with a message naming it.
set -euo pipefail
exe=$1 db=$2 work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo '{"level": 2, "quads": [0, 1, 2, 3, 4, 5, 6, 7]}' > "$work/region.json"
echo '{"level": 2, "quads": [[0, "high"], [1, "medium"]], "background": "none"}' > "$work/target.json"
gene=$("$exe" query --db "$db" --section 6 --region thalamus --target high --top 1 --json \
       | python3 -c 'import json,sys; print(json.load(sys.stdin)["results"][0]["gene"])')
for norm in l1 chi2; do
  for target in high none "gene:$gene" "paint:$work/target.json"; do
    regions=("--region thalamus" "--region Isocortex --region CB" "--paint $work/region.json")
    [[ $target == paint:* ]] && regions=("--paint $work/region.json")
    for region in "${regions[@]}"; do
      multi=$("$exe" query --db "$db" --section 6 $region --target "$target" --norm $norm --top 4 --json)
      full=$("$exe" query --db "$db" --section 6 $region --target "$target" --norm $norm --top 4 --json --exhaustive)
      python3 - "$multi" "$full" <<'PY'
import json, sys
a, b = (json.loads(x) for x in sys.argv[1:3])
assert a["results"] and all(set(r) >= {"gene", "error"} for r in a["results"]), a
assert a["results"] == b["results"], (a["results"], b["results"])
PY
    done
  done
done
"$exe" query --db "$db" --section 6 --paint "$work/region.json" --target low --top 3 | grep -q "rank"
expect_error() {
  if out=$("$exe" "$@" 2>&1); then echo "expected failure: $*"; exit 1; fi
  echo "$out" | grep -qi "$pattern" || { echo "message for '$*' lacks '$pattern': $out"; exit 1; }
}
pattern="no region named" expect_error query --db "$db" --section 6 --region nowhere
pattern="no gene named" expect_error query --db "$db" --section 6 --region TH --target gene:nope
pattern="top k" expect_error query --db "$db" --section 6 --region TH --top 0
pattern="section" expect_error query --db "$db" --section 99 --region TH
pattern="level" expect_error query --db "$db" --section 6 --region TH --level 6
# Comparing level-3 quads: a full scan, the same with or without --exhaustive.
coarse=$("$exe" query --db "$db" --section 6 --region Isocortex --target "gene:$gene" --level 3 --top 3 --json)
coarse_full=$("$exe" query --db "$db" --section 6 --region Isocortex --target "gene:$gene" --level 3 --top 3 --json --exhaustive)
python3 - "$coarse" "$coarse_full" <<'PY'
import json, sys
a, b = (json.loads(x) for x in sys.argv[1:3])
assert a["level"] == 3 and a["engine"] == "exhaustive" and len(a["results"]) == 3, a
assert a["results"] == b["results"], (a["results"], b["results"])
PY
# Paint files go through the HTTP API's parser (query/query_json.h): its messages, after the file.
echo '{"level": 2, "quads": [0, 5, 0]}' > "$work/twice.json"
echo '{"level": 2, "quads": [[0, "hot"]]}' > "$work/hot.json"
echo '{"level": 2, "quads": [0], "colour": 1}' > "$work/key.json"
echo '{"level": 2, "quads": [0' > "$work/broken.json"
pattern="twice.json: region_paint.quads lists a quad twice" expect_error query --db "$db" --section 6 --paint "$work/twice.json"
pattern='hot.json: target.paint.quads.0..1.: "hot" is not an expression level' \
  expect_error query --db "$db" --section 6 --region TH --target "paint:$work/hot.json"
pattern='key.json: region_paint: unknown key "colour"' expect_error query --db "$db" --section 6 --paint "$work/key.json"
pattern="broken.json: not valid JSON" expect_error query --db "$db" --section 6 --paint "$work/broken.json"
echo "query CLI ok"
