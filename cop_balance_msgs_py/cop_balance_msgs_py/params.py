"""Declare-once ROS parameters: description, unit, range, read-only, validated batches.

The pattern of generate_parameter_library, in plain rclpy: a node lists ``ParamSpec`` rows once;
``ParameterTable`` declares them with full ``ParameterDescriptor``s (so ``ros2 param describe``
shows unit and range), refuses a batch of changes whole if any value is non-finite, out of range,
not one of the allowed choices, or rejected by the node's own ``apply`` (which builds the core's
frozen dataclass), and calls ``apply`` with the merged values otherwise. The start-up values
(``table.values``, range-checked) are the node's to apply, once it is ready to. A ``designed``
spec is declared without a value (a statically typed, uninitialized parameter, rclpy's way to
tell "not set"): where no parameter file or ``-p`` sets it, it is in ``table.unset``, holds its
spec's default in ``table.values``, and the node designs it and sets it (``set_designed``).
"""

from typing import Any, Callable, Dict, Sequence

from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from cop_balance_msgs_py.paramspec import ParamSpec, renamed_hint  # noqa: F401 (re-exported)


class ParameterTable:
    """Declares the specs on a node and guards every change."""

    def __init__(self, node: Node, specs: Sequence[ParamSpec],
                 apply: Callable[[Dict[str, Any]], None]) -> None:
        self._node = node
        self.specs = {s.name: s for s in specs}
        self._apply = apply
        self.unset = set()
        self.values: Dict[str, Any] = {}
        for s in specs:
            try:
                if s.designed:
                    node.declare_parameter(
                        s.name, Parameter.Type.from_parameter_value(s.default), s.descriptor())
                else:
                    node.declare_parameter(s.name, s.default, s.descriptor())
            except InvalidParameterTypeException as exc:     # e.g. -p rate_hz:=500 for 500.0
                raise ValueError(f'parameter {s.name}: a {type(s.default).__name__} is '
                                 f'expected ({exc.args[0]})') from None
            try:
                self.values[s.name] = self._plain(node.get_parameter(s.name).value)
            except ParameterUninitializedException:
                self.unset.add(s.name)
                self.values[s.name] = s.default
        problems = [r for s in specs if (r := s.check(self.values[s.name]))]
        if problems:
            raise ValueError('invalid parameters: ' + '; '.join(problems))
        # rcl hands a node every parameter of its section and rclpy keeps the ones the node
        # did not declare without a word (in Node._parameter_overrides; rclpy 7.1.6 has no
        # public accessor): a misspelt gain would run with its default unseen. Said once.
        self.ignored = sorted(set(getattr(node, '_parameter_overrides', {}))
                              - set(node._parameters))
        if self.ignored:
            node.get_logger().warning(
                f'parameters given to {node.get_name()} that it does not declare, ignored: '
                f'{", ".join(self.ignored)}{renamed_hint(self.ignored)} (its parameters: '
                'ros2 param list)')
        node.add_on_set_parameters_callback(self._on_set)

    def set_designed(self, values: Dict[str, Any]) -> None:
        """Set the designed values of unset parameters (validated and applied as any change;
        raises ValueError with the reason if refused)."""
        results = self._node.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        refused = [r.reason for r in results if not r.successful]
        if refused:
            raise ValueError('; '.join(refused))
        self.unset -= set(values)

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
        self.unset -= {prm.name for prm in params}     # set now: no longer designed
        if changed:
            self._node.get_logger().info(f'parameters changed: {changed}')
        return SetParametersResult(successful=True)
