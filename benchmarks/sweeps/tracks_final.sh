#!/bin/bash
# final sweep of issue 17, in priority order; each stage its own bench output dir
# SNAP: a checkout of the commit to sweep (default: here); OUT: where the runs go; PYTHON: the interpreter;
# PLANNER: the planner swept (default sh-mpc, which tracks since issue 17; sh-mpc-tracking before);
# ONLY: run just these stages (labels, space-separated), so two processes can share the list.
# Combine with benchmarks/tracks_summary.py OUT/* --out docs/bench/tracks.
cd "${SNAP:-.}"
run() { # label planner scenarios seeds
  if [ -n "$ONLY" ] && [[ " $ONLY " != *" $1 "* ]]; then return; fi
  PYTHONPATH="${SNAP:-.}" nice -n 10 "${PYTHON:-python}" -c "import sys; from evaluation.cli import main; sys.argv=['sh-gym','bench','--planners','$2','--scenarios','$3','--seeds','$4','--workers','1','--no-progress','--no-plots','--out','${OUT:-results/tracks_final}/$1']; sys.exit(main())" > ${OUT:-results/tracks_final}/$1.log 2>&1
}
P="${PLANNER:-sh-mpc}"
mkdir -p ${OUT:-results/tracks_final}
run a_dyn $P Dynamic 0-49
run b_static $P NarrowGap,Window,Forest,Clutter 0-9
run c_moving $P Crowd,Dynamic:speed=1.2 0-9
run d_dyn $P Dynamic 50-149
run e_static $P NarrowGap,Forest,Clutter 10-29
run f_moving $P Crowd,Dynamic:speed=1.2 10-19
run g_dyn $P Dynamic 150-299
run h_static $P NarrowGap,Forest,Clutter 30-49
run i_corr $P Corridor,Window 0-49
run j_truth sh-mpc-tracking-truth Dynamic 0-49
