"""`make demo`: a small bench of every registered planner on NarrowGap, Forest and Clutter.

    python -m evaluation.demo --out results [--seeds 0-4] [--workers 2]

Same as `sh-gym demo`; writes results/episodes.csv, summary.md, summary.csv and
plots/. Rerunning resumes (episodes already in episodes.csv are skipped).
"""

import sys

from evaluation.cli import main

if __name__ == "__main__":
    sys.exit(main(["demo", *sys.argv[1:]]))
