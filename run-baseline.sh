#!/usr/bin/env bash
# Set up (if needed), build the FMUs and the SSP, and run the main job on the thesis' baseline
# (car + caravan of Appendix F, test condition 1): the stability analysis over 15-30 m/s.
# Results land in out/baseline/ (stability.json, stability.png).
set -euo pipefail
cd "$(dirname "$0")"
bash scripts/setup-venv
.venv/bin/caravan-cosim build --out build
.venv/bin/caravan-cosim stability --out out/baseline "$@"
