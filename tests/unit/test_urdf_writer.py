"""The URDF writer of ``cop-balance robot urdf`` (robot_tools/urdf_writer.py): what it refuses
in a dimension file, and how it says so."""

from pathlib import Path

import pytest
import yaml

from cop_balance_tools.robot_tools.urdf_writer import urdf_from_dims, urdf_from_file

ROOT = Path(__file__).resolve().parents[2]
DIMS = yaml.safe_load((ROOT / 'config' / 'robots' / 'cop_biped.yaml').read_text())


@pytest.mark.parametrize('plant', ['double_support', 'upright'])
def test_a_dimension_file_of_the_earlier_format_is_told_the_key_to_use(tmp_path, plant):
    # The earlier format named the plant model `model`; the key is `plant` now. The error must
    # say so, not only that 'model' is unknown - whichever model the old file names (an
    # upright file's other keys would otherwise be reported missing for the biped).
    dims = dict(DIMS) if plant == 'double_support' else yaml.safe_load(
        (ROOT / 'config' / 'robots' / 'cop_upright.yaml').read_text())
    dims['model'] = dims.pop('plant')
    f = tmp_path / 'old.yaml'
    f.write_text(yaml.safe_dump(dims))
    with pytest.raises(ValueError) as err:
        urdf_from_file(f)
    assert str(err.value) == ("robot dimensions: unknown keys ['model'] (renamed: use 'plant' "
                              "instead of 'model')")


def test_an_unknown_key_is_named_and_a_missing_one_too():
    with pytest.raises(ValueError, match=r"unknown keys \['leg_lenght'\]$"):
        urdf_from_dims({**DIMS, 'leg_lenght': 0.3})
    short = {k: v for k, v in DIMS.items() if k != 'leg_com'}
    with pytest.raises(ValueError, match=r"missing \['leg_com'\], unknown \[\]"):
        urdf_from_dims(short)
