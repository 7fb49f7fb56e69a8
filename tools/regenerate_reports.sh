#!/usr/bin/env bash
# Regenerate every number the README quotes, with the commands the README prints next to them,
# into docs/results/ (the committed example results; runs of your own go to reports/).
# Its wall time on 2 cores is in docs/results/MACHINE.md. Run from the repository root;
# FPFM_RESULTS=DIR writes elsewhere.
set -euo pipefail
R="${FPFM_RESULTS:-docs/results}"
EXPERIMENTS="narrow_passage close_obstacles local_minimum_line local_minimum_sine"
log() { printf '\n== %s  (%s)\n' "$*" "$(date +%T)"; }
mkdir -p "$R"
# from scratch: results of earlier code would be carried over or resumed, not regenerated
for d in $EXPERIMENTS seed-2021 seed-7 worlds ablation grouped grouped-yaml naive blend tune tune-suite; do
  rm -rf "${R:?}/$d"
done
rm -f "$R/compare_overview.md"
{
  echo "# Where these results were made"
  echo
  echo "- date: $(date -u +%Y-%m-%dT%H:%MZ)"
  echo "- machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
  echo "- fpfm: $(fpfm --version | head -1), $(python --version)"
  echo "- load average at the start: $(cut -d' ' -f1-3 /proc/loadavg)"
} > "$R/MACHINE.md"
start=$SECONDS

log "FIS against fixed gains, blocks of 20 pairs up to 80 -> $R/<e>/compare.*, $R/compare_overview.md"
for e in $EXPERIMENTS; do fpfm compare "$e" --jobs 2 --out "$R"; done
log "Tables 1-2 and figures -> $R/narrow_passage/report.md"
fpfm report narrow_passage --reports "$R"
log "The same design at two more base seeds -> $R/seed-2021/, $R/seed-7/"
for s in 2021 7; do
  for e in $EXPERIMENTS; do fpfm compare "$e" --jobs 2 --seed "$s" --out "$R/seed-$s"; done
done

log "Every claim under the reconstruction's free choices -> $R/<e>/robustness/"
for e in $EXPERIMENTS; do fpfm robustness "$e" --jobs 2 --out "$R"; done

log "Generated worlds: 50 of each family, FIS against fixed gains -> $R/worlds/<family>/"
for e in $EXPERIMENTS; do fpfm compare --suite "$e:50" --jobs 2 --out "$R"; done
log "Every claim under the free choices on 20 generated worlds -> $R/worlds/<family>/robustness/"
for e in $EXPERIMENTS; do fpfm robustness --suite "$e:20" --jobs 2 --out "$R"; done

log "Rule ablation: the FIS against itself without each rule group, 20 pairs -> $R/ablation/"
for e in $EXPERIMENTS; do
  fpfm compare "$e" --jobs 2 --runs 20 --out "$R/ablation" \
      --controllers fis,fis_no_target,fis_no_obstacle,fis_no_neighbour,fixed
done

log "The same with grouped perception -> $R/grouped/"
mkdir -p "$R/grouped-yaml"
for e in $EXPERIMENTS; do
  fpfm validate "$e" --resolved > "$R/grouped-yaml/$e.yaml"
  python - "$R/grouped-yaml/$e.yaml" <<'PY'
import sys, yaml
path = sys.argv[1]
data = yaml.safe_load(open(path))
data.setdefault("controller", {}).setdefault("perception", {})["model"] = "grouped"
yaml.safe_dump(data, open(path, "w"), sort_keys=False)
PY
  fpfm compare "$R/grouped-yaml/$e.yaml" --jobs 2 --runs 20 --out "$R/grouped"
done

log "Naive fixed gains 0.5/0.5/0.5, 20 pairs -> $R/naive/"
for e in $EXPERIMENTS; do
  fpfm compare "$e" --jobs 2 --runs 20 --fixed-gains 0.5,0.5,0.5 --out "$R/naive"
done

log "Eq. (3)'s jump: blend sweep -> $R/blend/"
fpfm sweep narrow_passage --runs 20 --jobs 2 --vary controller.blend=0,0.05,0.1,0.2 --out "$R/blend"

log "Geometry of the narrow passage -> $R/narrow_passage/sweep-controller.r_obs-wall_y-<id>/"
fpfm sweep narrow_passage --jobs 2 --out "$R" --vary controller.r_obs=0.15:0.35:5 \
    --vary 'wall_y:world.obstacles[0].center[1]&-world.obstacles[1].center[1]=0.45:0.65:5'

log "WLAN delay and loss -> $R/<e>/sweep-comms.delay-comms.drop/"
for e in $EXPERIMENTS; do
  fpfm sweep "$e" --runs 10 --jobs 2 --out "$R" --vary comms.delay=0,0.1,0.2,0.5 --vary comms.drop=0,0.1
done

log "The README's replay -> $R/narrow_passage/animations/fis-seed1.gif (docs/animate.md)"
fpfm animate "$R/narrow_passage" --width 640 --speed 5 --show forces \
    --out "$R/narrow_passage/animations/fis-seed1.gif"
log "Tuned FIS against tuned fixed gains -> $R/tune/"
fpfm tune --trials 64 --runs 3 --heldout 20 --heldout-worlds 50 --population 16 --jobs 2 --out "$R/tune"
log "Tuned on 10 generated worlds per family, re-scored on the 50 after them -> $R/tune-suite/"
fpfm tune --suite narrow_passage:10,close_obstacles:10,local_minimum_line:10,local_minimum_sine:10 \
    --trials 32 --runs 1 --heldout 1 --heldout-worlds 50 --population 16 --jobs 2 --out "$R/tune-suite"

echo "- wall time of this script: $(( (SECONDS - start) / 60 )) min $(( (SECONDS - start) % 60 )) s" \
  >> "$R/MACHINE.md"
log done
