#!/usr/bin/env bash
# Convergence study of the in-hand contact phase (the ground-truth issue): for each setting,
# simulate N O_s tosses and print the chatter, the release defect against the rigid carry and
# the wall time, from `tossnet summary`.
#
# Usage: experiments/contact_study.sh OUT_DIR N "name:key=value,key=value" ...
#   e.g. experiments/contact_study.sh /tmp/study 200 "rigid:pad_youngs_modulus_pa=0" \
#        "it8:solver_iterations=8"
# Keys are fields of the [grasp] table (`tossnet config`). TOSSNET (default: target/release/tossnet)
# names the binary; OBJECTS an object library TOML (default: the built-in one).
set -euo pipefail
out=$1; n=$2; shift 2
bin=${TOSSNET:-target/release/tossnet}
objects=()
[ -n "${OBJECTS:-}" ] && objects=(--objects "$OBJECTS")
mkdir -p "$out"
for spec in "$@"; do
  name=${spec%%:*}; kv=${spec#*:}
  cfg="$out/$name.toml"
  "$bin" config > "$cfg.full"
  # Replace each key inside the [grasp] table of the default configuration.
  python3 - "$cfg.full" "$cfg" "$kv" <<'PY'
import sys
src, dst, kv = sys.argv[1:]
over = dict(p.split("=", 1) for p in kv.split(",") if p)
lines, table = [], None
for line in open(src):
    s = line.strip()
    if s.startswith("["):
        table = s
    key = s.split("=", 1)[0].strip()
    if table == "[grasp]" and key in over:
        line = f"{key} = {over.pop(key)}\n"
    lines.append(line)
if over:
    sys.exit(f"unknown [grasp] keys: {', '.join(over)}")
open(dst, "w").writelines(lines)
PY
  rm -rf "$out/$name"
  start=$(date +%s.%N)
  "$bin" "${objects[@]}" simulate --preset O_s --n "$n" --seed 0 --out "$out/$name" --config "$cfg" > /dev/null 2>&1
  end=$(date +%s.%N)
  "$bin" "${objects[@]}" summary --data "$out/$name" > "$out/$name.summary"
  printf '== %s (%s): %.1f s for %s tosses\n' "$name" "$kv" "$(echo "$end - $start" | bc)" "$n"
  grep -E "F/T chatter|largest force jump|\|Δv\| of the CoM|\|Δω\| |translation " "$out/$name.summary"
done
