"""Fall detection: excess tilt, or the base touching the ground."""


class FallDetector:
    """A fall is |roll| or |pitch| beyond the limit (a larger one in the air) or base contact."""

    def __init__(self, config, base_geom):
        self.cfg = config
        self.base_geom = base_geom

    def check(self, euler, data, in_flight):
        """The reason of a fall, or "" when the robot has not fallen."""
        # In the air a pitched base is no fall yet: only a larger tilt counts there.
        tilt = self.cfg.max_tilt_flight if in_flight else self.cfg.max_tilt
        if abs(euler[0]) > tilt or abs(euler[1]) > tilt:
            return f"tilt roll={euler[0]:.2f} pitch={euler[1]:.2f} rad"
        if data.ncon and self.base_geom in data.contact.geom.ravel().tolist():
            return "base touched the ground"
        return ""
