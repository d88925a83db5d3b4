"""The `caravan-cosim` command line: its commands over the co-simulation master (`master`)
and the analyses (`analysis`); neither of those imports this package."""
