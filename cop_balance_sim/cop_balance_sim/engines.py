"""The registry of simulator backends: which class simulates each plant model (the
contract's model names) in each physics engine. Classes are named by module, so asking for one
engine imports that engine only (no pybullet for a MuJoCo run, and neither for the list of
choices)."""

from importlib import import_module

from cop_balance_msgs_py.contract import MODEL_DOUBLE_SUPPORT, MODEL_UPRIGHT

from cop_balance_sim.interface import SimBackend

#: engine -> model -> 'module:class' of its backend (cop_balance_sim.interface.SimBackend).
ENGINES = {
    'pybullet': {MODEL_DOUBLE_SUPPORT: 'cop_balance_sim.backend:PybulletBackend',
                 MODEL_UPRIGHT: 'cop_balance_sim.upright_backend:UprightBackend'},
    'mujoco': {MODEL_DOUBLE_SUPPORT: 'cop_balance_sim.mujoco_backend:MujocoBackend'},
}


def backend_class(values) -> type:
    """The backend class the parameter values (``engine``, ``model``) choose (ValueError: none
    for that pair)."""
    engine = ENGINES[values['engine']]
    if values['model'] not in engine:
        raise ValueError(f'engine {values["engine"]} has no {values["model"]} model (it '
                         f'simulates {", ".join(engine)})')
    module, name = engine[values['model']].split(':')
    cls = getattr(import_module(module), name)
    assert issubclass(cls, SimBackend), cls
    return cls
