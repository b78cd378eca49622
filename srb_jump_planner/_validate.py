"""Small checks shared by the YAML loaders: each raises ConfigError naming the field.

A bad value is shown cut to 80 characters (safe_io.short): YAML can hold values far too
large to print.
"""

import math

from .errors import ConfigError
from .safe_io import short


def require(data, key, prefix=""):
    """Return data[key] or raise ConfigError naming the missing dotted field."""
    if not isinstance(data, dict) or key not in data:
        raise ConfigError(f"{prefix}{key}", "missing")
    return data[key]


def number(value, field, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False):
    """Return value as a finite float inside [lo, hi] (or open ends), else raise ConfigError."""
    left, right = "(" if lo_open else "[", ")" if hi_open else "]"
    allowed = f"the allowed range {left}{lo:g}, {hi:g}{right}"
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(field, f"expected a number, got {short(value)}") from None
    except OverflowError:  # an integer beyond any float
        raise ConfigError(field, f"{short(value)} outside {allowed}") from None
    low_bad = x <= lo if lo_open else x < lo
    high_bad = x >= hi if hi_open else x > hi
    if not math.isfinite(x) or low_bad or high_bad:
        raise ConfigError(field, f"{x!r} outside {allowed}")
    return x


def vector(value, field, length, lo=-math.inf, hi=math.inf):
    """Return value as a tuple of `length` finite floats, else raise ConfigError."""
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise ConfigError(field, f"expected a list of {length} numbers, got {short(value)}")
    return tuple(number(v, f"{field}[{i}]", lo, hi) for i, v in enumerate(value))


def choice(value, field, allowed):
    """Return value if it is one of `allowed`, else raise ConfigError listing them."""
    if value not in allowed:
        raise ConfigError(field, f"{short(value)} is not one of {', '.join(map(str, allowed))}")
    return value


def integer(value, field, lo, hi):
    """Return value as an int inside [lo, hi], else raise ConfigError."""
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(field, f"{short(value)} is not an integer in [{lo}, {hi}]")
    return value
