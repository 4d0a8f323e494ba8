"""The registry of simulator backends: which class simulates each plant model (the
contract's model names) in each physics engine. Classes are named by module, so asking for one
engine imports that engine only (no pybullet for a MuJoCo run, and neither for the list of
choices)."""

from importlib import import_module

from cop_balance_msgs_py.contract import PLANT_DOUBLE_SUPPORT, PLANT_UPRIGHT

from cop_balance_sim.interface import SimBackend

#: engine -> model -> 'module:class' of its backend (cop_balance_sim.interface.SimBackend).
ENGINES = {
    'pybullet': {PLANT_DOUBLE_SUPPORT: 'cop_balance_sim.backend:PybulletBackend',
                 PLANT_UPRIGHT: 'cop_balance_sim.upright_backend:UprightBackend'},
    'mujoco': {PLANT_DOUBLE_SUPPORT: 'cop_balance_sim.mujoco_backend:MujocoBackend'},
}


def backend_class(values) -> type:
    """The backend class the parameter values (``engine``, ``plant``) choose (ValueError: none
    for that pair)."""
    engine = ENGINES[values['engine']]
    if values['plant'] not in engine:
        raise ValueError(f'engine {values["engine"]} has no {values["plant"]} model (it '
                         f'simulates {", ".join(engine)})')
    module, name = engine[values['plant']].split(':')
    cls = getattr(import_module(module), name)
    assert issubclass(cls, SimBackend), cls
    return cls
