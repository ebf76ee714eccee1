#!/usr/bin/env bash
# Time and peak memory of `certifier_node certify` (default formulation) on the ring family,
# one fresh process per size and binary, stages from the JSON (sampling_seconds,
# solve_seconds = build + solve + verify of level 0 and the hierarchy), peak RSS and wall
# clock from /usr/bin/time -v. Usage:
#   certifier/bench/scaling.sh GENERATOR_BIN "50 200 1000" LABEL=BIN [LABEL=BIN ...]
# GENERATOR_BIN writes the scenarios (`generate-ring`, N <= 10,000); each LABEL=BIN certifies.
set -u
gen=$1; sizes=$2; shift 2
dir=$(mktemp -d)
printf '%-8s %6s %10s %10s %10s %9s  %s\n' binary N wall_s sampling_s solve_s peak_MiB verdict
for n in $sizes; do
  "$gen" generate-ring --n "$n" >"$dir/ring$n.toml" || exit 1
  for spec in "$@"; do
    label=${spec%%=*}; bin=${spec#*=}
    /usr/bin/time -v -o "$dir/time" "$bin" certify --scenario "$dir/ring$n.toml" --json --quiet \
      >"$dir/out.json" 2>"$dir/err"
    wall=$(awk -F': ' '/Elapsed \(wall clock\)/ {n=split($2,a,":"); s=0; for(i=1;i<=n;i++) s=s*60+a[i]; print s}' "$dir/time")
    rss=$(awk -F': ' '/Maximum resident set size/ {printf "%.1f", $2/1024}' "$dir/time")
    python3 - "$dir/out.json" "$label" "$n" "$wall" "$rss" "$dir/err" <<'PY'
import json, sys
path, label, n, wall, rss, err = sys.argv[1:]
try:
    r = json.load(open(path))
except Exception:
    print(f"{label:<8} {n:>6} {wall:>10}  (no JSON: {open(err).read().strip()[:80]})")
    sys.exit()
print(f"{label:<8} {n:>6} {float(wall):>10.2f} {r['sampling_seconds']:>10.2f} {r['solve_seconds']:>10.2f} {float(rss):>9.1f}  {r['verdict']}")
PY
  done
done
rm -rf "$dir"
