"""Declare-once ROS parameters: description, unit, range, read-only, validated batches.

The pattern of generate_parameter_library, in plain rclpy: a node lists ``ParamSpec`` rows once;
``ParameterTable`` declares them with full ``ParameterDescriptor``s (so ``ros2 param describe``
shows unit and range), refuses a batch of changes whole if any value is non-finite, out of range,
not one of the allowed choices, or rejected by the node's own ``apply`` (which builds the core's
frozen dataclass), and calls ``apply`` with the merged values otherwise. The start-up values
(``table.values``, range-checked) are the node's to apply, once it is ready to.
"""

from typing import Any, Callable, Dict, Sequence

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from cop_balance_msgs_py.paramspec import ParamSpec  # noqa: F401 (re-exported)


class ParameterTable:
    """Declares the specs on a node and guards every change."""

    def __init__(self, node: Node, specs: Sequence[ParamSpec],
                 apply: Callable[[Dict[str, Any]], None]) -> None:
        self._node = node
        self.specs = {s.name: s for s in specs}
        self._apply = apply
        for s in specs:
            node.declare_parameter(s.name, s.default, s.descriptor())
        self.values: Dict[str, Any] = {s.name: self._plain(node.get_parameter(s.name).value)
                                       for s in specs}
        problems = [r for s in specs if (r := s.check(self.values[s.name]))]
        if problems:
            raise ValueError('invalid parameters: ' + '; '.join(problems))
        node.add_on_set_parameters_callback(self._on_set)

    @staticmethod
    def _plain(value: Any) -> Any:
        if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
            return [v for v in value]
        return value

    def _on_set(self, params: Sequence[Parameter]) -> SetParametersResult:
        if not any(prm.name in self.specs for prm in params):
            return SetParametersResult(successful=True)   # not ours (use_sim_time, derived)
        merged = dict(self.values)
        for prm in params:
            spec = self.specs.get(prm.name)
            if spec is None:
                continue  # e.g. use_sim_time, handled by rclpy
            value = self._plain(prm.value)
            if type(spec.default) is float and isinstance(value, int) \
                    and not isinstance(value, bool):
                value = float(value)
            if prm.type_ != Parameter.Type.from_parameter_value(spec.default) \
                    and not (type(spec.default) is float and isinstance(value, float)):
                return SetParametersResult(
                    successful=False,
                    reason=f'{prm.name}: expected {type(spec.default).__name__}, '
                           f'got {type(value).__name__}')
            reason = spec.check(value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            merged[prm.name] = value
        try:
            self._apply(dict(merged))
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        changed = {k: v for k, v in merged.items() if self.values.get(k) != v}
        self.values = merged
        if changed:
            self._node.get_logger().info(f'parameters changed: {changed}')
        return SetParametersResult(successful=True)
