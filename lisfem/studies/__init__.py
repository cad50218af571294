"""Studies built on solves: continuation sweeps, grids, pseudo-arclength branches and
fits, with their CSV and plots."""
