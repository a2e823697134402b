#!/usr/bin/env bash
# Every figure and table of the README and docs/, regenerated from the commands that made them.
#
#   bash docs/figures.sh            # runs into outputs/figures/, copies the figures to docs/img/
#   bash docs/figures.sh --quick       # all but the c1 x c2 and global sensitivity studies
#   bash docs/figures.sh --calibrate   # also reruns swarm-calibrate (about 50 min on 2 cores)
#   bash docs/figures.sh --large       # also the 64-robot large-scene study (about 35 min)
#
# Tables are printed (swarm-report) and left in each run directory as report.md; the README and
# docs quote them. Runs on the CPU; about 10 min on a 2-core machine without --calibrate (the
# global sensitivity studies of docs/sensitivity.md add about 13 min).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=outputs/figures
IMG=docs/img
mkdir -p "$OUT" "$IMG"

calibrated_figures() {  # the calibrated winner's Figs. 6-8 from docs/calibration/formation/, redrawn
    python docs/calibrated_figures.py docs/calibration/formation "$OUT/calibration_figures"
    cp "$OUT/calibration_figures/fig6_fig7_u_trap.png" "$IMG/calibrated_fig6_fig7_u_trap.png"
    cp "$OUT/calibration_figures/fig8_wall.png" "$IMG/calibrated_fig8_wall.png"
}

sim() {  # sim NAME OVERRIDES...: one swarm-sim run into $OUT/NAME
    local name=$1; shift
    swarm-sim hydra.run.dir="$OUT/$name" "$@"
}

# the default reading under the calibrated limits (bare swarm-sim), both paper cases
sim u_trap
sim wall scenario=paper_wall
cp "$OUT/u_trap/trajectory.png" "$IMG/u_trap_trajectory.png"
cp "$OUT/u_trap/distances.png" "$IMG/u_trap_distances.png"
cp "$OUT/wall/trajectory.png" "$IMG/wall_trajectory.png"

# the wall case's formation, link by link (docs/calibration.md): under r_alpha = 20.2371 (the
# preset before the formation criterion, whose link graph broke) and under the preset
sim wall_formation_20.2371 scenario=paper_wall sim.record_every=10 gains.r_alpha=20.2371
sim wall_formation scenario=paper_wall sim.record_every=10
python docs/wall_formation.py "$OUT/wall_formation_20.2371" --figure "$IMG/wall_formation.png"
python docs/wall_formation.py "$OUT/wall_formation"
# how the preset's outcome depends on r_alpha (120 variants, under a minute)
swarm-sweep sweep=r_alpha hydra.run.dir="$OUT/r_alpha"
python docs/stats.py "$OUT/r_alpha" --r-alpha

# what the limits prevent: the reading that escapes unlimited, by ejection; the literal reading
sim u_trap_escape_unlimited model=escape_unlimited limits=none
sim u_trap_literal_unlimited model=paper_literal limits=none
sim u_trap_literal model=paper_literal
cp "$OUT/u_trap_escape_unlimited/trajectory.png" "$IMG/u_trap_escape_unlimited_trajectory.png"
cp "$OUT/u_trap_literal_unlimited/trajectory.png" "$IMG/u_trap_literal_trajectory.png"

# a large scene on the neighbour path: 1024 robots through a forest (about 6 min on 2 cores)
sim large_forest scenario=forest scenario.n_robots=1024 'scenario.size=[2000,1200]' \
    sim.n_steps=20000
cp "$OUT/large_forest/large_scene.png" "$IMG/large_scene_forest.png"
# the same forest under the neighbourhood reading (docs/large_swarms.md; about 3 min on 2 cores)
sim large_forest_neighbourhood scenario=forest scenario.n_robots=1024 'scenario.size=[2000,1200]' \
    sim.n_steps=20000 model.obstacle_sum=neighbourhood
cp "$OUT/large_forest_neighbourhood/large_scene.png" "$IMG/large_scene_forest_neighbourhood.png"

# the main job: the default study, limited and unlimited side by side
swarm-sweep hydra.run.dir="$OUT/default"
cp "$OUT/default/heatmap.png" "$IMG/default_heatmap.png"
python docs/stats.py "$OUT/default"     # reached, contacts, stalls, peak speeds per reading

# the interpretation tables, under the calibrated limits and without limits (docs/readings.md:
# at the r_alpha they were made with, the calibrated value before the formation criterion)
swarm-sweep sweep=interpretations gains.r_alpha=20.2371 hydra.run.dir="$OUT/interpretations"
swarm-sweep sweep=interpretations limits=none gains.r_alpha=20.2371 \
    hydra.run.dir="$OUT/interpretations_unlimited"
swarm-report "$OUT/interpretations" | tee "$OUT/interpretations/report.md"
swarm-report "$OUT/interpretations_unlimited" | tee "$OUT/interpretations_unlimited/report.md"

# which (c1, c2) escape random U-traps under the limits (102 800 variants: about 10 min)
if [[ "${1:-}" != "--quick" ]]; then
    swarm-sweep sweep=c1_c2_escape hydra.run.dir="$OUT/c1_c2_escape"
    cp "$OUT/c1_c2_escape/heatmap.png" "$IMG/c1_c2_escape_heatmap.png"
    # global sensitivity of docs/sensitivity.md: Saltelli (49 152 variants, about 11 min) and
    # Morris (10 240) designs; the script writes its figures to docs/img/ and prints the tables
    swarm-sweep sweep=global_sensitivity hydra.run.dir="$OUT/global_sensitivity"
    swarm-sweep sweep=global_sensitivity_morris hydra.run.dir="$OUT/global_sensitivity_morris"
    python docs/global_sensitivity.py "$OUT/global_sensitivity" "$OUT/global_sensitivity_morris"
fi

# the large-scene study of docs/large_swarms.md (112 variants of 64 robots, about 35 min on 2
# cores): its maps, its tables, and the copy of its table the sensitivity notebook reads
if [[ "${1:-}" == "--large" ]]; then
    swarm-sweep sweep=large_scenes hydra.run.dir="$OUT/large_scenes"
    python docs/large_scenes.py "$OUT/large_scenes" --img "$IMG" --copy docs/results/large_scenes
fi

# the search answers of docs/search.md, under the calibrated limits
search() {  # search NAME OVERRIDES...: one swarm-search run into $OUT/NAME
    local name=$1; shift
    swarm-search hydra.run.dir="$OUT/$name" "$@"
}
search search_paper_u_trap search_study=paper_u_trap_c1c2 search=grid search.grid_num=16 \
    budget=256 front_top=3
search search_u_trap search_study=u_trap_c1c2 search=grid search.grid_num=10 budget=100 front_top=3
search search_link_gains search_study=link_gains search=sobol budget=64 front_top=3

if [[ "${1:-}" == "--calibrate" ]]; then
    swarm-calibrate hydra.run.dir="$OUT/calibration"   # the full grid (about 7 min)
    # the rerun with the formation criterion (a few minutes), 'left' read as the heading's turn
    # (the preset's ranking), then the same runs ranked under the figure's left (copied: the
    # study is complete there, so only the ranking, robustness and figures are redone)
    swarm-calibrate sweep=calibration_formation calibration.refine_rounds=0 \
        hydra.run.dir="$OUT/calibration_formation"
    rm -rf "$OUT/calibration_formation_figure"
    cp -r "$OUT/calibration_formation" "$OUT/calibration_formation_figure"
    swarm-calibrate sweep=calibration_formation calibration.refine_rounds=0 calibration.left=figure \
        hydra.run.dir="$OUT/calibration_formation_figure"
fi
if [[ -d "$OUT/calibration" ]]; then
    python docs/stats.py "$OUT/calibration" --calibration   # the counts of docs/calibration.md
else
    # no calibration run here: the committed winner (docs/calibration/formation/contenders.csv) rerun on
    # both paper cases and drawn, as swarm-calibrate's last stage does (about a minute)
    calibrated_figures
fi
if [[ -d "$OUT/calibration_formation" ]]; then
    cp "$OUT/calibration_formation/fig6_fig7_u_trap.png" "$IMG/calibrated_fig6_fig7_u_trap.png"
    cp "$OUT/calibration_formation/fig8_wall.png" "$IMG/calibrated_fig8_wall.png"
    python docs/stats.py "$OUT/calibration_formation" --calibration
fi
echo "figures in $IMG, runs in $OUT"
