"""One base class for every input the project refuses, so the CLIs report them alike."""


class SwarmJaxError(ValueError):
    """Bad input, refused before any compute; the message names the key and the rule."""


#: Seeds are drawn into 64-bit generators (JAX's PRNGKey, numpy's, scipy's QMC engines): a seed
#: is an integer in [0, 2^63), so that every one of them takes it as given.
SEED_LIMIT = 2 ** 63


def check_seed(key: str, value) -> int:
    """``value`` as a seed, or :class:`SwarmJaxError` naming ``key``."""
    import numbers

    import numpy as np

    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise SwarmJaxError(f"{key} must be an integer seed, got {value!r}")
    if not 0 <= int(value) < SEED_LIMIT:
        raise SwarmJaxError(f"{key} must be in [0, 2^63), got {value}")
    return int(value)


def check_type(name: str, value, cls, hint: str = ""):
    """``value`` if it is a ``cls``, else :class:`SwarmJaxError` naming the argument (a string
    where a ``Scenario`` belongs would otherwise fail deep inside with an AttributeError)."""
    if not isinstance(value, cls):
        got = type(value).__name__
        shown = f" {value!r}"[:60] if isinstance(value, str | int | float) else ""
        raise SwarmJaxError(f"{name} must be a swarm_jax.{cls.__name__}{hint}, got {got}{shown}")
    return value
