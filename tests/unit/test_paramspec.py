"""cop_balance_msgs_py.paramspec: one parameter's declaration, its checks, the dataclasses
built from declared values, the renamed-key hint."""

from dataclasses import dataclass
import math

import pytest

from cop_balance_msgs_py.paramspec import build, defaults, ParamSpec, renamed_hint

KF = ParamSpec('kf', 787.5, 'K_f', 'N m/(m s)', (0.0, 20000.0))


def test_range_finiteness_and_choices_are_checked_with_the_name():
    assert KF.check(600.0) is None and KF.check(0.0) is None and KF.check(20000.0) is None
    assert KF.check(-1.0) == 'kf: -1.0 is outside the range [0.0, 20000.0] N m/(m s)'
    assert KF.check(math.inf) == 'kf: value inf is not finite'
    assert KF.check(math.nan) == 'kf: value nan is not finite'
    mode = ParamSpec('ankle_mode', 'distribute', 'd', choices=('distribute', 'free'))
    assert mode.check('free') is None
    assert mode.check('fixed') == "ankle_mode: 'fixed' is not one of distribute, free"


def test_every_element_of_a_list_is_checked_and_a_bool_is_no_number():
    bias = ParamSpec('load_cell_bias', [0.0] * 4, 'b', 'N', (-50.0, 50.0))
    assert bias.check([0.1, -0.2, 0.0, 49.0]) is None
    assert 'outside the range' in bias.check([0.0, 51.0, 0.0, 0.0])
    assert 'not finite' in bias.check([0.0, math.nan])
    flag = ParamSpec('allow', False, 'a', range=(0.0, 0.5))
    assert flag.check(True) is None          # True is no 1.0 beyond the range


def test_descriptor_carries_unit_range_and_read_only():
    d = KF.descriptor()
    assert d.name == 'kf' and d.description == 'K_f [N m/(m s)]' and not d.read_only
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == \
        (0.0, 20000.0)
    n = ParamSpec('solver_iterations', 100, 'i', range=(1, 10000), read_only=True).descriptor()
    assert n.read_only and (n.integer_range[0].from_value, n.integer_range[0].to_value) == \
        (1, 10000)
    c = ParamSpec('engine', 'pybullet', 'e', choices=('pybullet', 'mujoco')).descriptor()
    assert c.additional_constraints == 'one of: pybullet, mujoco'


@dataclass(frozen=True)
class Gains:
    kp: float
    kf: float
    x_f: float


def test_build_takes_declared_values_by_name_and_derived_ones_given():
    specs = (ParamSpec('kp', 81.89, 'K_p'), KF, ParamSpec('unrelated', 1, 'u'))
    assert defaults(specs) == {'kp': 81.89, 'kf': 787.5, 'unrelated': 1}
    g = build(Gains, {**defaults(specs), 'kf': 600.0}, x_f=0.0625)
    assert g == Gains(kp=81.89, kf=600.0, x_f=0.0625)
    with pytest.raises(KeyError, match='Gains: no parameter value for x_f'):
        build(Gains, defaults(specs))


def test_a_renamed_key_names_the_new_one():
    assert renamed_hint(['kp', 'kf']) == ''
    assert renamed_hint(['model']) == " (renamed: use 'plant' instead of 'model')"
