#!/usr/bin/env bash
# Regenerate every number the README and reports/ quote, with the commands the README prints
# next to them. About 15-25 minutes on 2 cores. Run from the repository root.
set -euo pipefail
EXPERIMENTS="narrow_passage close_obstacles local_minimum_line local_minimum_sine"
log() { printf '\n== %s  (%s)\n' "$*" "$(date +%T)"; }

log "FIS against fixed gains, 20 paired runs each -> reports/<e>/compare.*, reports/compare_overview.md"
for e in $EXPERIMENTS; do fpfm compare "$e" --jobs 2; done
log "Tables 1-2 and figures -> reports/narrow_passage/report.md"
fpfm report narrow_passage

log "The same with grouped perception -> reports/grouped/"
mkdir -p reports/grouped-yaml
for e in $EXPERIMENTS; do
  fpfm validate "$e" --resolved > "reports/grouped-yaml/$e.yaml"
  python - "reports/grouped-yaml/$e.yaml" <<'PY'
import sys, yaml
path = sys.argv[1]
data = yaml.safe_load(open(path))
data.setdefault("controller", {}).setdefault("perception", {})["model"] = "grouped"
yaml.safe_dump(data, open(path, "w"), sort_keys=False)
PY
  fpfm compare "reports/grouped-yaml/$e.yaml" --jobs 2 --out reports/grouped
done

log "Naive fixed gains 0.5/0.5/0.5 -> reports/naive/"
for e in $EXPERIMENTS; do fpfm compare "$e" --jobs 2 --fixed-gains 0.5,0.5,0.5 --out reports/naive; done

log "Eq. (3)'s jump: blend sweep -> reports/blend/"
fpfm sweep narrow_passage --runs 20 --jobs 2 --vary controller.blend=0,0.05,0.1,0.2 --out reports/blend

log "Geometry of the narrow passage -> reports/narrow_passage/sweep-wall_y-controller.r_obs/"
fpfm sweep narrow_passage --jobs 2 --vary controller.r_obs=0.15:0.35:5 \
    --vary 'wall_y:world.obstacles[0].center[1]&-world.obstacles[1].center[1]=0.45:0.65:5'

log "WLAN delay and loss -> reports/<e>/sweep-comms.delay-comms.drop/"
for e in $EXPERIMENTS; do
  fpfm sweep "$e" --runs 10 --jobs 2 --vary comms.delay=0,0.1,0.2,0.5 --vary comms.drop=0,0.1
done

log "The README's replay -> reports/narrow_passage/animations/fis-seed1.gif (docs/animate.md)"
fpfm animate reports/narrow_passage --width 640 --speed 5 --show forces \
    --out reports/narrow_passage/animations/fis-seed1.gif
log done
