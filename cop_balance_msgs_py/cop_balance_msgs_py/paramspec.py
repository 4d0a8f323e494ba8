"""One parameter's declaration: name, default, description, unit, range or choices, read-only.

No rclpy here, so that the numpy-only plant models can declare their parameters;
:mod:`cop_balance_msgs_py.params` declares the specs on a node (``ParameterTable``).
"""

import dataclasses
from dataclasses import dataclass
import math
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default, human description and unit, optional range or choices.

    ``designed``: where the parameters do not set it, the node designs the value (e.g. gains
    from the robot description); ``default`` is then the design for the shipped robot, what
    the documentation and the shipped parameter file give."""

    name: str
    default: Any
    description: str
    unit: str = ''
    range: Optional[Tuple[float, float]] = None
    choices: Optional[Tuple[str, ...]] = None
    read_only: bool = False
    designed: bool = False

    def descriptor(self):
        """The rcl_interfaces ParameterDescriptor (``ros2 param describe`` shows it)."""
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
        text = self.description + (f' [{self.unit}]' if self.unit else '')
        d = ParameterDescriptor(name=self.name, description=text, read_only=self.read_only)
        if self.choices:
            d.additional_constraints = 'one of: ' + ', '.join(self.choices)
        if self.range is not None:
            lo, hi = self.range
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
            elif isinstance(self.default, float):
                d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                             to_value=float(hi), step=0.0)]
            else:
                d.additional_constraints = f'each element in [{lo}, {hi}]'
        return d

    def check(self, value: Any) -> Optional[str]:
        """A reason why ``value`` is not acceptable, or None."""
        values = list(value) if isinstance(value, (list, tuple)) else [value]
        for v in values:
            if isinstance(v, float) and not math.isfinite(v):
                return f'{self.name}: value {v} is not finite'
            if self.range is not None and isinstance(v, (int, float)) \
                    and not isinstance(v, bool):
                lo, hi = self.range
                if not lo <= v <= hi:
                    return f'{self.name}: {v} is outside the range [{lo}, {hi}] {self.unit}'
            if self.choices is not None and v not in self.choices:
                return f'{self.name}: {v!r} is not one of {", ".join(self.choices)}'
        return None


#: Keys renamed in an earlier release, in parameter files and robot dimension files: old ->
#: new. A file that still uses an old key is refused with the new one named.
RENAMED = {'model': 'plant'}


def renamed_hint(keys: Sequence[str]) -> str:
    """'' or, for the renamed ones among ``keys``, what to write instead: " (renamed: use
    'plant' instead of 'model')"."""
    old = [k for k in keys if k in RENAMED]
    if not old:
        return ''
    return ' (renamed: ' + ', '.join(f"use '{RENAMED[k]}' instead of '{k}'" for k in old) + ')'


def defaults(specs: Sequence[ParamSpec]) -> Dict[str, Any]:
    """{name: default} of these declarations: the only place a parameter's default is
    written."""
    return {s.name: s.default for s in specs}


def build(cls, values: Mapping[str, Any], **given: Any):
    """The dataclass ``cls`` (a law's parameters, its fields named as the node's parameters,
    without defaults of their own) from a node's parameter ``values`` by name; ``given``: the
    fields the node derives (from the robot description) instead of reading them. KeyError
    names a field neither sets."""
    names = [f.name for f in dataclasses.fields(cls)]
    missing = [n for n in names if n not in given and n not in values]
    if missing:
        raise KeyError(f'{cls.__name__}: no parameter value for {", ".join(missing)}')
    return cls(**{n: given[n] if n in given else values[n] for n in names})
