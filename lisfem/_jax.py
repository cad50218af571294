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



class Float64Error(RuntimeError):
    """JAX is not computing in float64 (``jax_enable_x64`` was switched off)."""


def require_float64():
    """Raise :class:`Float64Error` unless JAX computes in float64; cheap (a config read), so
    every solve calls it: code that switched ``jax_enable_x64`` off after lisfem was imported
    would otherwise make Newton fail in float32 with no word about why."""
    if not jax.config.read("jax_enable_x64"):
        raise Float64Error(
            "lisfem needs JAX in float64, but jax_enable_x64 is off (something switched it off "
            "after lisfem was imported); switch it back on with "
            "jax.config.update('jax_enable_x64', True) before solving")


__all__ = ["jax", "jnp", "require_float64", "Float64Error"]
