"""Fall detection: excess tilt, or the base touching the ground."""

import numpy as np

from sim_bridge.control import kernels


class FallDetector:
    """A fall is |roll| or |pitch| beyond the limit (a larger one in the air) or base contact.

    rm: the `sim_bridge.model.RobotModel` (its base's colliding geoms and the floor). Only
    the base's contacts with the floor count.
    """

    def __init__(self, config, rm):
        self.cfg = config
        self.base_geoms = frozenset(int(g) for g in rm.base_geoms)
        self.floor_geom = int(rm.floor_geom)
        self._is_base = np.zeros(rm.model.ngeom, dtype=bool)   # per geom: the base's
        self._is_base[list(self.base_geoms)] = True

    def check(self, euler, data, in_flight, contacts=False):
        """The reason of a fall, or "" when the robot has not fallen.

        contacts: `ControlContext.contacts()` of `data` where known (None: no contact).
        """
        # In the air a pitched base is no fall yet: only a larger tilt counts there.
        tilt = self.cfg.max_tilt_flight if in_flight else self.cfg.max_tilt
        if abs(euler[0]) > tilt or abs(euler[1]) > tilt:
            return f"tilt roll={euler[0]:.2f} pitch={euler[1]:.2f} rad"
        if contacts is False:
            contacts = (data.contact.geom, None) if data.ncon else None
        if contacts is not None and kernels.base_contact(contacts[0], self.floor_geom,
                                                         self._is_base):
            return "base touched the ground"
        return ""
