"""cop_balance_msgs_py.description: the robot's dimensions from its URDF (the only place they are
written), the load cells' positions of eq. (18), and clear refusals of a bad description."""

import math
from pathlib import Path
import random

import pytest

from cop_balance_controller.cop_feedback import cop_from_corners, corner_positions
from cop_balance_msgs_py.description import cell_cop, DescriptionError, load

from robots import ROBOT, UPRIGHT, URDF


def test_the_shipped_biped_has_the_cells_of_eq_18():
    assert ROBOT.plant == 'double_support' and len(ROBOT.joint_names) == 4
    assert ROBOT.cell_world_x == pytest.approx(corner_positions(ROBOT.x_f, ROBOT.l_f))
    assert ROBOT.support_half_width == pytest.approx(ROBOT.x_f + ROBOT.l_f)
    assert ROBOT.weight == pytest.approx(ROBOT.total_mass * 9.80665, rel=1e-3)


def test_the_true_cop_and_the_controllers_are_one_formula():
    """contract.cell_cop at the description's cells (the sim's /sim/true_cop, the reports) and
    the core's eq. (18): the same CoP to rounding, NaN without load."""
    rnd = random.Random(1)
    for _ in range(200):
        F = [rnd.uniform(0.0, 30.0) for _ in range(4)]
        assert cell_cop(F, ROBOT.cell_world_x) == pytest.approx(
            cop_from_corners(*F, ROBOT.x_f, ROBOT.l_f)[0], abs=1e-15)
    assert math.isnan(cell_cop([0.0] * 4, ROBOT.cell_world_x))


def test_the_upright_body_has_heel_and_toe():
    assert UPRIGHT.plant == 'upright' and len(UPRIGHT.cell_world_x) == 2
    heel, toe = UPRIGHT.cell_world_x
    assert heel < 0.0 < toe


@pytest.mark.parametrize('edit, message', [
    (lambda t: t[:200], 'not valid XML'),
    (lambda t: t.replace('<robot', '<robut', 1).replace('</robot>', '</robut>'),
     'root element <robut>'),
    (lambda t: t.replace('<mass value="', '<mass value="-', 1), 'must be > 0'),
])
def test_a_bad_description_is_refused_naming_what_is_wrong(edit, message):
    text = Path(URDF).read_text()
    assert load(text).name == ROBOT.name
    with pytest.raises(DescriptionError, match=message):
        load(edit(text))
    with pytest.raises(DescriptionError, match='the upright model needs|revolute'):
        load(text, 'upright')
