#!/usr/bin/env bash
# Set up (if needed), build the FMUs and the SSP, and run the main job on the thesis' baseline
# (car + caravan of Appendix F, test condition 1): the stability analysis over 15-30 m/s.
# Results land in out/baseline/ (stability.json, stability.png).
set -euo pipefail
cd "$(dirname "$0")"
bash scripts/setup-venv
# build only where the FMUs or the .ssp are missing or older than what they are built from: a rebuilt
# .ssp is another .ssp to the stability job, which then runs again what it has (it resumes otherwise)
# (what the build reads: the FMUs' code and data, the systems, and the master's .ssp writer)
sources="fmus car_fmu caravan_fmu towball_fmu driver_fmu vehicle_physics ssp master/ssp_*.py
         master/system_description.py master/units.py pyproject.toml"
stale=0
for ssp in build/CarCaravan.ssp build/CarAlone.ssp; do
  # shellcheck disable=SC2086
  if [ ! -f "$ssp" ] || [ -n "$(find $sources -newer "$ssp" -type f -not -path '*/__pycache__/*' -print -quit)" ]; then
    stale=1
  fi
done
if [ "$stale" = 1 ]; then
  .venv/bin/caravan-cosim build --out build
fi
.venv/bin/caravan-cosim stability --out out/baseline "$@"
