"""Studies: what users do with a system (host side).

* ``scenario``       scenarios: a system file, parameter sets and an experiment (TOML)
* ``run``            one scenario run: results.csv, summary.json, plots (``fltrack run``)
* ``results``        reading results CSVs, the headline figures of a run
* ``convergence``    co-simulation error against the communication step (``fltrack convergence``)
* ``richardson``     the reference from the co-simulation under step halving (the math)
* ``verify``         co-simulation against coupled model exchange or that reference (``fltrack verify``)
* ``plots``          the figures
* ``console``        what is printed on stderr while working: phase lines, a run's progress
* ``sweep``          many runs of a scenario over grids and distributions, on Dask (``fltrack sweep``)
"""
