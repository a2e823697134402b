"""One base class for every input the project refuses, so the CLIs report them alike."""


class SwarmJaxError(ValueError):
    """Bad input, refused before any compute; the message names the key and the rule."""


#: Seeds are drawn into 64-bit generators (JAX's PRNGKey, numpy's, scipy's QMC engines): a seed
#: is an integer in [0, 2^63), so that every one of them takes it as given.
SEED_LIMIT = 2 ** 63


def check_seed(key: str, value) -> int:
    """``value`` as a seed, or :class:`SwarmJaxError` naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise SwarmJaxError(f"{key} must be an integer seed, got {value!r}")
    if not 0 <= value < SEED_LIMIT:
        raise SwarmJaxError(f"{key} must be in [0, 2^63), got {value}")
    return value
