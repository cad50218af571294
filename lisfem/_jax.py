"""JAX set-up shared by every module that compiles kernels: float64, checked.

Importing this module enables ``jax_enable_x64`` before any array exists. If float64 cannot be
had (for example because another library created arrays first with x64 off), it raises a clear
error instead of letting the solver compute silently in float32.
"""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402

if jnp.zeros(1).dtype != jnp.float64:  # pragma: no cover - defensive
    raise RuntimeError("lisfem needs JAX in float64 (jax_enable_x64); it is not in effect")

__all__ = ["jax", "jnp"]
