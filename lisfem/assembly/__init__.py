"""Energy, constraints and their exact derivatives, assembled sparsely from JAX kernels."""
