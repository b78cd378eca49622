"""Node parameters that mean what they say: described, typed, ranged, read-only where fixed.

Each node lists its parameters as `Param`s. `declare` declares them (a value out of range is
refused already there, so a bad override stops the node with the reason); the node then
resolves the values it really uses (an empty "from config" default becomes the config's value,
a range known only once the robot is loaded is added) and `finalize` stores those values and
locks the read-only ones, so `ros2 param get` answers what the node uses. Changes at run time
go through the node's own on-set-parameters callback, which applies them or refuses them with
a reason (`refuse`).
"""

from dataclasses import dataclass

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.parameter import Parameter


@dataclass(frozen=True)
class Param:
    """One parameter: name, default (its type is the parameter's), description, limits."""

    name: str
    default: object
    description: str
    read_only: bool = False
    range: tuple = None  # (lo, hi), inclusive, for numbers

    def descriptor(self, read_only=False, range=None):  # noqa: A002 - the ROS field name
        """ParameterDescriptor of this parameter (read-only and range as given)."""
        desc = ParameterDescriptor(
            name=self.name, description=self.description, read_only=read_only,
            type=Parameter.Type.from_parameter_value(self.default).value)
        lo_hi = range or self.range
        if lo_hi is not None:
            lo, hi = lo_hi
            if isinstance(self.default, float):
                desc.floating_point_range = [FloatingPointRange(
                    from_value=float(lo), to_value=float(hi), step=0.0)]
            else:
                desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
            desc.additional_constraints = f"{lo} <= {self.name} <= {hi}"
        return desc


def declare(node, params):
    """Declare `params` on `node` (writable until `finalize`); returns {name: value}."""
    return {p.name: node.declare_parameter(p.name, p.default, p.descriptor()).value
            for p in params}


def finalize(node, params, values, ranges=None):
    """Store the values the node uses, add late ranges and lock the read-only parameters.

    values: {name: effective value} (only the changed ones need to be given);
    ranges: {name: (lo, hi)} known only after start-up (e.g. the robot's stand heights).
    Call before adding the on-set-parameters callback.
    """
    ranges = ranges or {}
    changed = [Parameter(p.name, value=values[p.name]) for p in params
               if p.name in values and node.get_parameter(p.name).value != values[p.name]]
    for param, result in zip(changed, node.set_parameters(changed)):
        if not result.successful:
            raise ValueError(f"{param.name}: {param.value!r} refused: {result.reason}")
    for p in params:
        if p.read_only or p.name in ranges:
            node.set_descriptor(p.name, p.descriptor(p.read_only, ranges.get(p.name)))


def refuse(reason):
    """A SetParametersResult that refuses a change, with the reason shown by `ros2 param set`."""
    return SetParametersResult(successful=False, reason=reason)


def accept():
    """A SetParametersResult that accepts a change."""
    return SetParametersResult(successful=True)
