#!/bin/sh
# Fits the behaviour set (examples/behaviour_set.rs) with one binary, and
# runs `report-tables` (the report's Tables 2 and 5), into OUT; the
# diagnosis time, the one field that differs between two runs of the same
# binary, is masked. Compare two binaries' OUT with `diff -r`.
#
#   sh sysid/scripts/behaviour-set.sh BIN LOGS OUT
set -eu
bin=$1 logs=$2 out=$3
mkdir -p "$out"
for csv in "$logs"/*.csv; do
  name=$(basename "$csv" .csv)
  "$bin" fit --data "$csv" --model "$logs/$name.toml" --out "$out/$name" --quiet
done
mkdir -p "$out/tables"
"$bin" report-tables --out "$out/tables" > "$out/tables/stdout.txt"
for f in $(find "$out" -name summary.json -o -name report.md); do
  sed -i -e 's/"diagnosis_s": [0-9.e+-]*/"diagnosis_s": MASKED/' -e 's/^- diagnosis time: [0-9.]* s/- diagnosis time: MASKED s/' "$f"
done
