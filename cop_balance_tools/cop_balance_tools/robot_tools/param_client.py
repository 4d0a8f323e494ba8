"""``cop-balance param``: list, get, set, dump and load parameters of a running node over the
standard parameter services (the wire protocol of ``ros2 param``), for machines without ros2cli.

  cop-balance param list NODE
  cop-balance param get NODE NAME
  cop-balance param set NODE NAME VALUE      (VALUE in YAML syntax, as ros2 param set)
  cop-balance param dump NODE [-o FILE]      (a params YAML that load and --params-file read)
  cop-balance param load NODE FILE           (one atomic batch: refused whole or applied whole)

Each waits up to ``--timeout`` s (default 10) for the node's parameter service and again for
its answer, as ``ros2 param``'s ``--timeout`` does. A parameter declared with a type but no value
yet (the controller's gains until they are designed from the robot description) reads as
"Parameter not set." (as ``ros2 param get``), can be set (with its declared type), and is left
out of a dump (named in its first line, a comment).
"""

import math
import sys
import time
from typing import Any, Dict, List

import yaml

TIMEOUT = 10.0


class ParamError(Exception):
    """A user-facing failure (node absent, unknown parameter, refused change)."""


def parameter_value_to_python(value) -> Any:
    from rcl_interfaces.msg import ParameterType as T
    return {
        T.PARAMETER_BOOL: lambda v: v.bool_value,
        T.PARAMETER_INTEGER: lambda v: v.integer_value,
        T.PARAMETER_DOUBLE: lambda v: v.double_value,
        T.PARAMETER_STRING: lambda v: v.string_value,
        T.PARAMETER_BYTE_ARRAY: lambda v: list(v.byte_array_value),
        T.PARAMETER_BOOL_ARRAY: lambda v: list(v.bool_array_value),
        T.PARAMETER_INTEGER_ARRAY: lambda v: list(v.integer_array_value),
        T.PARAMETER_DOUBLE_ARRAY: lambda v: list(v.double_array_value),
        T.PARAMETER_STRING_ARRAY: lambda v: list(v.string_array_value),
        T.PARAMETER_NOT_SET: lambda v: None,
    }[value.type](value)


def coerce(value: Any, like: Any) -> Any:
    """Give a YAML-parsed value the type of the current one where that is lossless
    (300 for a double parameter becomes 300.0, [1, 2] for a double array [1.0, 2.0])."""
    if isinstance(like, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(like, list) and like and isinstance(like[0], float) and isinstance(value, list):
        return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                for v in value]
    return value


class ParamClient:
    """Parameter service client of one remote node."""

    def __init__(self, node_name: str, interrupts, timeout: float = TIMEOUT) -> None:
        """``interrupts``: the tool's :class:`~cop_balance_msgs_py.runtime.Interrupts`, checked
        while it waits for the node and its answer (rclpy's own signal handlers are not
        installed: they shut the context down wherever the signal lands); ``timeout`` [s]: the
        longest wait for the node's service, and for its answer."""
        if not timeout > 0.0:
            raise ParamError(f'--timeout must be > 0 s, got {timeout}')
        self.timeout = timeout
        import rclpy
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions
        from rcl_interfaces.srv import (DescribeParameters, GetParameters, ListParameters,
                                        SetParameters, SetParametersAtomically)
        self.target = node_name if node_name.startswith('/') else '/' + node_name
        self.interrupts = interrupts
        if not rclpy.ok():
            rclpy.init(args=['cop_balance_param', '--ros-args', '-r',
                             '__node:=cop_balance_param_client'],
                       signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node('cop_balance_param_client')
        self.clients = {
            'list': self.node.create_client(ListParameters, self.target + '/list_parameters'),
            'get': self.node.create_client(GetParameters, self.target + '/get_parameters'),
            'describe': self.node.create_client(DescribeParameters,
                                                self.target + '/describe_parameters'),
            'set': self.node.create_client(SetParameters, self.target + '/set_parameters'),
            'atomic': self.node.create_client(SetParametersAtomically,
                                              self.target + '/set_parameters_atomically'),
        }
        self._types = {'list': ListParameters, 'get': GetParameters,
                       'describe': DescribeParameters, 'set': SetParameters,
                       'atomic': SetParametersAtomically}

    def close(self) -> None:
        import rclpy
        self.node.destroy_node()
        rclpy.try_shutdown()

    def _call(self, kind: str, **fields):
        import rclpy
        client = self.clients[kind]
        deadline = time.monotonic() + self.timeout
        while not client.service_is_ready():
            self.interrupts.check()
            if time.monotonic() > deadline:
                raise ParamError(f'node {self.target} not found (no {kind} parameter service '
                                 f'within {self.timeout:g} s; check the name and '
                                 'ROS_DOMAIN_ID)')
            time.sleep(0.05)
        future = client.call_async(self._types[kind].Request(**fields))
        deadline = time.monotonic() + self.timeout
        while not future.done():
            self.interrupts.check()
            if time.monotonic() > deadline:
                raise ParamError(f'{self.target} did not answer the {kind} request')
            rclpy.spin_once(self.node, timeout_sec=0.05)
        self.interrupts.check()
        return future.result()

    def names(self) -> List[str]:
        return sorted(self._call('list').result.names)

    def get(self, names: List[str]) -> Dict[str, Any]:
        """The values; None for a parameter declared but not set yet."""
        values = self._call('get', names=names).values
        if len(values) == len(names):
            return {n: parameter_value_to_python(v) for n, v in zip(names, values)}
        # rclpy's parameter service answers nothing when one of the names is not declared, or
        # declared without a value yet; describe tells the two apart.
        if len(self.describe(names)) != len(names):
            missing = [n for n in names if not self.describe([n])]
            raise ParamError(f'{self.target} has no parameter {missing[0]!r}'
                             if len(missing) == 1
                             else f'{self.target} does not declare {", ".join(missing)}')
        out = {}
        for n in names:
            got = self._call('get', names=[n]).values
            out[n] = parameter_value_to_python(got[0]) if got else None
        return out

    def like(self, name: str, current: Any) -> Any:
        """``current``, or for a parameter not set yet a value of its declared type (what
        :func:`coerce` converts a new value like)."""
        if current is not None:
            return current
        from rcl_interfaces.msg import ParameterType as T
        kind = self.describe([name])[0].type
        return {T.PARAMETER_DOUBLE: 0.0, T.PARAMETER_INTEGER: 0,
                T.PARAMETER_DOUBLE_ARRAY: [0.0]}.get(kind)

    def describe(self, names: List[str]):
        return self._call('describe', names=names).descriptors

    def set(self, values: Dict[str, Any], atomic: bool = False) -> List[str]:
        """Set values; returns the failure reasons (empty: all applied)."""
        from rclpy.parameter import Parameter
        params = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        if atomic:
            result = self._call('atomic', parameters=params).result
            return [] if result.successful else [result.reason or 'refused']
        results = self._call('set', parameters=params).results
        return [f'{k}: {r.reason or "refused"}' for k, r in zip(values, results)
                if not r.successful]


def _parse_value(text: str) -> Any:
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ParamError(f'cannot parse value {text!r}: {exc}')
    if isinstance(value, float) and not math.isfinite(value):
        return value  # sent as is: the node refuses it with its reason
    return value


def _format(value: Any) -> str:
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...').strip()


def run(args) -> int:
    from cop_balance_msgs_py.runtime import Interrupts
    with Interrupts() as interrupts:
        client = ParamClient(args.node, interrupts, args.timeout)
        try:
            return _action(client, args)
        finally:
            client.close()


def _action(client: ParamClient, args) -> int:
    if args.action == 'list':
        names = client.names()
        for name, d in zip(names, client.describe(names)):
            flags = ' (read-only)' if d.read_only else ''
            print(f'  {name}: {d.description}{flags}')
    elif args.action == 'get':
        value = client.get([args.name])[args.name]
        print('Parameter not set.' if value is None else _format(value))
    elif args.action == 'set':
        current = client.get([args.name])[args.name]
        value = coerce(_parse_value(args.value), client.like(args.name, current))
        failures = client.set({args.name: value})
        if failures:
            raise ParamError('refused: ' + '; '.join(failures))
        print('Set parameter successful')
    elif args.action == 'dump':
        names = client.names()
        got = client.get(names)
        values = {k: v for k, v in got.items() if v is not None}
        unset = sorted(set(got) - set(values))
        text = (f'# not set: {", ".join(unset)}\n' if unset else '') + yaml.safe_dump(
            {client.target.lstrip('/'): {'ros__parameters': values}}, sort_keys=True)
        if args.output:
            with open(args.output, 'w') as f:
                f.write(text)
            print(f'wrote {len(values)} parameters to {args.output}')
        else:
            sys.stdout.write(text)
    elif args.action == 'load':
        try:
            with open(args.file) as f:
                data = yaml.safe_load(f) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise ParamError(f'cannot read {args.file}: {exc}')
        # The node's section by its full name (/robot1/cop_balance_controller), without
        # the leading slash, or by the bare node name (a file written for any namespace).
        key = client.target.lstrip('/')
        section = (data.get(key) or data.get('/' + key) or data.get(key.rsplit('/', 1)[-1])
                   or data.get('/**') or {})
        wanted = section.get('ros__parameters', {}) if isinstance(section, dict) else {}
        if not wanted:
            raise ParamError(f'{args.file} has no "{key}: ros__parameters:" section')
        current = client.get(list(wanted))
        changes = {k: coerce(v, client.like(k, current[k])) for k, v in wanted.items()
                   if coerce(v, client.like(k, current[k])) != current[k]}
        if not changes:
            print('nothing to change')
            return 0
        failures = client.set(changes, atomic=True)
        if failures:
            raise ParamError('refused, nothing changed: ' + '; '.join(failures))
        print(f'set {len(changes)} parameters: {", ".join(sorted(changes))}')
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser('param', help='list/get/set/dump/load parameters of a running node')
    actions = p.add_subparsers(dest='action', required=True)
    a = actions.add_parser('list')
    a.add_argument('node')
    a = actions.add_parser('get')
    a.add_argument('node')
    a.add_argument('name')
    a = actions.add_parser('set')
    a.add_argument('node')
    a.add_argument('name')
    a.add_argument('value')
    a = actions.add_parser('dump')
    a.add_argument('node')
    a.add_argument('-o', '--output', default=None)
    a = actions.add_parser('load')
    a.add_argument('node')
    a.add_argument('file')
    for a in actions.choices.values():
        a.add_argument('--timeout', type=float, default=TIMEOUT, metavar='S',
                       help=f'wait this long for the node, and for its answer [s] '
                       f'(default {TIMEOUT:g})')
    p.set_defaults(func=run)
