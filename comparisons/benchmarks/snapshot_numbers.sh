#!/usr/bin/env bash
# Save every number a refactor must keep: each study's runs.csv and table.csv (at a few
# seeds, which take the same code paths as the full runs), the paper's Tables 1-2 at
# 100 seeds, and the golden cases' signals. Run it on the code before and after a change
# of structure, then `diff -r BEFORE AFTER`: a refactor changes no byte.
#
#   bash comparisons/benchmarks/snapshot_numbers.sh OUT_DIR [SEEDS]
#
# Runs from the repository it lives in (the current directory's toolbox is imported).
set -euo pipefail
cd "$(dirname "$0")/../.."
out="$1"; seeds="${2:-5}"
mkdir -p "$out"
for toml in comparisons/*/*.toml; do
  case "$toml" in comparisons/benchmarks/*) continue ;; esac
  name="$(basename "$(dirname "$toml")")_$(basename "$toml" .toml)"
  extra=()
  [ "$name" = baselines_lti ] && extra=(--import comparisons/baselines/lti_model.py)
  python -W ignore -m toolbox run "$toml" --seeds "$seeds" --out "$out/tmp_$name" --quiet "${extra[@]}" >/dev/null
  for f in runs.csv table.csv; do
    [ -f "$out/tmp_$name/$f" ] && cp "$out/tmp_$name/$f" "$out/${name}__$f"
  done
  rm -rf "$out/tmp_$name"
done
python -W ignore -m toolbox reproduce paper --out "$out/tmp_paper" --seeds 100 >/dev/null
cp "$out"/tmp_paper/table*.csv "$out/" && rm -rf "$out/tmp_paper"
python -W ignore - "$out" <<'PY'
import sys
import numpy as np
sys.path.insert(0, "tests")
import golden_cases
arrays = {f"{name}__{signal}": values for name, case in golden_cases.cases().items()
          for signal, values in golden_cases.run(case).items()}
np.savez(f"{sys.argv[1]}/golden_signals.npz", **arrays)
for key, values in arrays.items():
    with open(f"{sys.argv[1]}/golden__{key}.hex", "w") as fh:
        fh.write("\n".join(v.hex() for v in values.ravel().tolist()))
PY
ls "$out" | wc -l
