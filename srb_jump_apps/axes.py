"""Grid axes as the command line gives them: 'A:B:N', a list 'V1,V2,...' or one value.

Shared by `srb-jump library` and `srb-jump sweep`.
"""

import numpy as np


def parse_axis(option, text):
    """Grid values from 'a:b:n' (n values from a to b), 'v1,v2,...' or 'v'.

    ValueError names `option` and says what is accepted. Values are rounded to 1e-12 so that
    0.1 + 0.2 prints as 0.3; they must be finite and distinct.
    """
    text = str(text).strip()
    usage = "A:B:N (N values from A to B), a list V1,V2,... or one number"
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError
            lo, hi, count = float(parts[0]), float(parts[1]), parts[2].strip()
            if not count.isdigit() or int(count) < 1:
                raise ValueError(f"{option}: the count N of {text!r} must be an integer >= 1")
            n = int(count)
            if n == 1 and lo != hi:
                raise ValueError(f"{option}: {text!r} asks for one value between two ends; "
                                 "use N >= 2 or a single number")
            values = np.linspace(lo, hi, n) if n > 1 else np.array([lo])
        else:
            values = np.array([float(v) for v in text.split(",")])
    except ValueError as exc:
        if str(exc).startswith(option):
            raise
        raise ValueError(f"{option}: {text!r} is not {usage}") from None
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise ValueError(f"{option}: {text!r} must give finite numbers ({usage})")
    values = tuple(float(round(v, 12)) + 0.0 for v in values)  # + 0.0: no -0.0
    if len(set(values)) != len(values):
        raise ValueError(f"{option}: {text!r} repeats a value")
    return values
