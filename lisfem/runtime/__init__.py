"""Run-time plumbing: JAX in float64, compiled kernels kept on disk, the start-up
measures of the command line and the round-off perturbation mode."""
