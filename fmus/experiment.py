"""The default experiment, stated once: the FMUs declare it (FMI 2.0 DefaultExperiment), the .ssd
writer states it for the system, and the scenarios of the thesis' tests run for its stop time.
Plain numbers, light to import (the master reads them without pythonfmu)."""

START_TIME = 0.0     # s
STOP_TIME = 10.0     # s: the thesis' impulse test, from steady straight running through the decay (§6.5)
# s: a host that holds its inputs over a step (libcosim) couples the stiff link stably only below
# about 10 ms (README, "Where the 20 ms comes from"); the own master's variable steps go past it
STEP_SIZE = 0.005
