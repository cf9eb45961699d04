"""Experiments that drive the run pipeline from above: sweeps of knob settings on Dask, trade-off
tables and Pareto fronts, the two wall models compared on one scene, runs measured in their own
process, the scripted studies and the benchmarks. Nothing below this layer imports it."""
