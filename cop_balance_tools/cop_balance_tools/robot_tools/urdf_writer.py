"""A URDF from a small YAML of dimensions (``cop-balance robot urdf``), for either model.

Double support (the frontal five-link biped of section 4), every key required (SI units; the
paper's robot: config/robots/cop_biped.yaml): ``plant: double_support``, ``body_mass`` (M),
``leg_mass`` (m, each), ``foot_mass`` (m_f, each), ``leg_length`` (L, ankle to hip),
``leg_com`` (l, ankle to the leg's CoG), ``hip_half_width`` (l_B), ``foot_half_width`` (l_f,
ankle to a side edge: the load cells), ``initial_ankle_angle`` (theta_A0), ``hip_effort_limit``,
``ankle_effort_limit``.

Upright (the sagittal body on one foot of section 2): ``body_mass``, ``body_com_height`` (L),
``body_inertia`` (I about the ankle), ``foot_mass``, ``foot_half_length`` (l),
``ankle_effort_limit``, optional ``initial_angle``.

Omitted sizes and inertias follow from boxes and rods (:data:`RULES`, also in docs/robots.md):
body a box 2 l_B wide, 2 l_f deep, l_B / 2 high; legs slender rods of radius l_f / 3
(I = m L^2 / 12); feet boxes 2 l_f wide, 4 l_f long, l_f / 3 thick with the ankle at the middle
of the sole. Upright: foot a box 2 l long, l wide, l / 6 thick; body I = M L^2 + M (4 L / 3)^2 /
12 (a slab 4 L / 3 high) when omitted.
"""

import math
from pathlib import Path
from typing import Dict, Mapping

from cop_balance_msgs_py.contract import CORNER_NAMES, PLANT_DOUBLE_SUPPORT, PLANT_UPRIGHT
from cop_balance_msgs_py.paramspec import RENAMED, renamed_hint
from cop_balance_tools.robot_tools.ros2_control import seed_block, with_ros2_control

RULES = {
    'body box': '2 l_B wide, 2 l_f deep, l_B / 2 high',
    'legs': 'slender rods of radius l_f / 3: I = m L^2 / 12 about the CoG',
    'feet': 'boxes 2 l_f wide, 4 l_f long, l_f / 3 thick, ankle at the middle of the sole',
    'upright foot': 'a box 2 l long, l wide, l / 6 thick, ankle at the middle of the sole',
    'upright body': 'I = M L^2 + M (4 L / 3)^2 / 12 about the ankle when omitted',
}

BIPED_KEYS = ('body_mass', 'leg_mass', 'foot_mass', 'leg_length', 'leg_com', 'hip_half_width',
              'foot_half_width', 'initial_ankle_angle', 'hip_effort_limit',
              'ankle_effort_limit')
BIPED_OPTIONAL = ('name', 'body_inertia', 'leg_inertia', 'joint_velocity_limit')
UPRIGHT_KEYS = ('body_mass', 'body_com_height', 'foot_mass', 'foot_half_length',
                'ankle_effort_limit')
UPRIGHT_OPTIONAL = ('name', 'body_inertia', 'initial_angle', 'joint_velocity_limit')


def _n(v: float) -> str:
    """A number as the URDF writes it (10 significant digits)."""
    text = f'{v:.10g}'
    return '0' if text == '-0' else text


def _box_inertia(m: float, x: float, y: float, z: float):
    return m * (y * y + z * z) / 12.0, m * (x * x + z * z) / 12.0, m * (x * x + y * y) / 12.0


def _inertial(m, com_z, ixx, iyy, izz) -> str:
    return (f'    <inertial>\n      <origin xyz="0 0 {_n(com_z)}"/>\n'
            f'      <mass value="{_n(m)}"/>\n'
            f'      <inertia ixx="{_n(ixx)}" ixy="0" ixz="0" iyy="{_n(iyy)}" iyz="0" '
            f'izz="{_n(izz)}"/>\n    </inertial>\n')


def _check(dims: Mapping, keys, optional) -> Dict[str, float]:
    missing = [k for k in keys if k not in dims]
    unknown = [k for k in dims if k not in keys + optional + ('plant',)]
    if missing or unknown:
        raise ValueError((f'robot dimensions: missing {missing}, unknown {unknown}'
                          if missing else f'robot dimensions: unknown keys {unknown}')
                         + renamed_hint(unknown))
    out = {}
    for k, v in dims.items():
        if k in ('plant', 'name'):
            continue
        try:
            out[k] = float(v)
        except (TypeError, ValueError):
            raise ValueError(f'robot dimensions: {k} = {v!r} is not a number') from None
        if not math.isfinite(out[k]):
            raise ValueError(f'robot dimensions: {k} = {v!r} is not finite')
        if k not in ('initial_ankle_angle', 'initial_angle') and out[k] <= 0.0:
            raise ValueError(f'robot dimensions: {k} = {v!r} must be > 0')
    return out


def biped_urdf(dims: Mapping) -> str:
    """The URDF of a double-support robot with these dimensions (module docstring)."""
    d = _check(dims, BIPED_KEYS, BIPED_OPTIONAL)
    name = str(dims.get('name', 'cop_biped'))
    M, m, m_f = d['body_mass'], d['leg_mass'], d['foot_mass']
    L, l, l_B, l_f = d['leg_length'], d['leg_com'], d['hip_half_width'], d['foot_half_width']
    a = d['initial_ankle_angle']
    if not 0.0 < l < L:
        raise ValueError(f'robot dimensions: leg_com {l} must lie between 0 and leg_length {L}')
    vel = d.get('joint_velocity_limit', 20.0)
    bw, bd, bh = 2 * l_B, 2 * l_f, 0.5 * l_B
    ib = _box_inertia(M, bw, bd, bh)
    if 'body_inertia' in d:
        ib = (ib[0], d['body_inertia'], ib[2])
    r = l_f / 3.0
    i_rod = d.get('leg_inertia', m * L * L / 12.0)
    fw, fl, ft = 2 * l_f, 4 * l_f, l_f / 3.0
    i_f = _box_inertia(m_f, fw, fl, ft)
    parts = [
        '<?xml version="1.0"?>\n'
        f'<!-- {name}: frontal-plane biped of Ito et al. (IFAC 2003), section 4, written by\n'
        '     `cop-balance robot urdf` from its dimension file (edit that, not this).\n'
        '     Frame: x lateral (left positive), z up, every joint about the sagittal +y axis.\n'
        f'     M = {_n(M)} kg, m = {_n(m)} kg, m_f = {_n(m_f)} kg, L = {_n(L)} m, '
        f'l = {_n(l)} m, l_B = {_n(l_B)} m,\n'
        f'     l_f = {_n(l_f)} m, theta_A0 = {_n(a)} rad; feet {_n(fw)} x {_n(fl)} x {_n(ft)} m '
        'with the ankle axis at sole height. Only the feet collide. -->\n'
        f'<robot name="{name}">\n'
        '  <link name="pelvis">\n' + _inertial(M, 0.0, *ib) +
        f'    <visual><geometry><box size="{_n(bw)} {_n(bd)} {_n(bh)}"/></geometry></visual>\n'
        '  </link>\n']
    for side, x in (('right', -l_B), ('left', l_B)):
        parts.append(
            f'\n  <link name="{side}_leg">\n' + _inertial(m, -l, i_rod, i_rod, m * r * r / 2) +
            f'    <visual><origin xyz="0 0 {_n(-L / 2)}"/><geometry><cylinder radius="{_n(r)}" '
            f'length="{_n(L)}"/></geometry></visual>\n  </link>\n'
            f'  <joint name="{side}_hip" type="revolute">\n'
            f'    <parent link="pelvis"/><child link="{side}_leg"/>\n'
            f'    <origin xyz="{_n(x)} 0 0"/><axis xyz="0 1 0"/>\n'
            f'    <limit lower="-1.5" upper="1.5" effort="{_n(d["hip_effort_limit"])}" '
            f'velocity="{_n(vel)}"/>\n  </joint>\n'
            f'  <link name="{side}_foot">\n' + _inertial(m_f, ft / 2, *i_f) +
            f'    <visual><origin xyz="0 0 {_n(ft / 2)}"/><geometry><box size="{_n(fw)} '
            f'{_n(fl)} {_n(ft)}"/></geometry></visual>\n'
            f'    <collision><origin xyz="0 0 {_n(ft / 2)}"/><geometry><box size="{_n(fw)} '
            f'{_n(fl)} {_n(ft)}"/></geometry></collision>\n  </link>\n'
            f'  <joint name="{side}_ankle" type="revolute">\n'
            f'    <parent link="{side}_leg"/><child link="{side}_foot"/>\n'
            f'    <origin xyz="0 0 {_n(-L)}"/><axis xyz="0 1 0"/>\n'
            f'    <limit lower="-1.5" upper="1.5" effort="{_n(d["ankle_effort_limit"])}" '
            f'velocity="{_n(vel)}"/>\n  </joint>\n')
    # Initial posture of section 4 in URDF angles: q_RA = -a, q_RH = a, q_LH = -a, q_LA = a.
    hip, ankle = d['hip_effort_limit'], d['ankle_effort_limit']
    joints = [('right_ankle', ankle, -a), ('right_hip', hip, a),
              ('left_hip', hip, -a), ('left_ankle', ankle, a)]
    cells = dict(zip(CORNER_NAMES, (('right_foot', -l_f), ('right_foot', l_f),
                                    ('left_foot', -l_f), ('left_foot', l_f))))
    parts.append('\n' + seed_block(name, joints, [(c, *cells[c]) for c in CORNER_NAMES]))
    parts.append('</robot>\n')
    return with_ros2_control(''.join(parts), 'mock')


def upright_urdf(dims: Mapping) -> str:
    """The URDF of an upright (body on one foot) robot with these dimensions."""
    d = _check(dims, UPRIGHT_KEYS, UPRIGHT_OPTIONAL)
    name = str(dims.get('name', 'cop_upright'))
    M, L, m, l = d['body_mass'], d['body_com_height'], d['foot_mass'], d['foot_half_length']
    H = 4.0 * L / 3.0
    I = d.get('body_inertia', M * L * L + M * H * H / 12.0)
    i_cog = I - M * L * L
    if i_cog <= 0.0:
        raise ValueError(f'robot dimensions: body_inertia {I} about the ankle must exceed '
                         f'M L^2 = {M * L * L:.6g} (a body of positive size)')
    vel = d.get('joint_velocity_limit', 20.0)
    fl, fw, ft = 2 * l, l, l / 6.0
    i_f = _box_inertia(m, fl, fw, ft)
    bw, bd = 2 * l / 3, 5 * l / 3
    izz = M * (bw * bw + bd * bd) / 12.0
    text = (
        '<?xml version="1.0"?>\n'
        f'<!-- {name}: sagittal body-on-foot model of Ito et al. (IFAC 2003), section 2, written\n'
        '     by `cop-balance robot urdf` from its dimension file (edit that, not this).\n'
        '     Frame: x forward (toe), z up, the ankle turns about +y; theta = the joint angle.\n'
        f'     M = {_n(M)} kg, L = {_n(L)} m, I = {_n(I)} kg m^2 about the ankle, m = {_n(m)} kg,'
        f'\n     l = {_n(l)} m (heel and toe at -l, +l; ankle at sole height). Only the foot '
        'collides. -->\n'
        f'<robot name="{name}">\n'
        '  <link name="foot">\n' + _inertial(m, ft / 2, *i_f) +
        f'    <visual><origin xyz="0 0 {_n(ft / 2)}"/><geometry><box size="{_n(fl)} {_n(fw)} '
        f'{_n(ft)}"/></geometry></visual>\n'
        f'    <collision><origin xyz="0 0 {_n(ft / 2)}"/><geometry><box size="{_n(fl)} '
        f'{_n(fw)} {_n(ft)}"/></geometry></collision>\n  </link>\n\n'
        '  <link name="body">\n' + _inertial(M, L, i_cog, i_cog, izz) +
        f'    <visual><origin xyz="0 0 {_n(H / 2)}"/><geometry><box size="{_n(bw)} {_n(bd)} '
        f'{_n(H)}"/></geometry></visual>\n  </link>\n'
        '  <joint name="ankle" type="revolute">\n'
        '    <parent link="foot"/><child link="body"/>\n'
        '    <origin xyz="0 0 0"/><axis xyz="0 1 0"/>\n'
        f'    <limit lower="-1.0" upper="1.0" effort="{_n(d["ankle_effort_limit"])}" '
        f'velocity="{_n(vel)}"/>\n  </joint>\n\n' +
        seed_block(name, [('ankle', d['ankle_effort_limit'], d.get('initial_angle', 0.0))],
                   [('heel', 'foot', -l), ('toe', 'foot', l)]) +
        '</robot>\n')
    return with_ros2_control(text, 'mock')


def urdf_from_dims(dims: Mapping) -> str:
    old = [k for k in dims if k in RENAMED]
    if old:          # before the plant is read: an old file names it under its old key
        raise ValueError(f'robot dimensions: unknown keys {old}{renamed_hint(old)}')
    plant = dims.get('plant', PLANT_DOUBLE_SUPPORT)
    if plant == PLANT_DOUBLE_SUPPORT:
        return biped_urdf(dims)
    if plant == PLANT_UPRIGHT:
        return upright_urdf(dims)
    raise ValueError(f'robot dimensions: plant must be {PLANT_DOUBLE_SUPPORT} or '
                     f'{PLANT_UPRIGHT}, got {plant!r}')


def urdf_from_file(path) -> str:
    import yaml
    dims = yaml.safe_load(Path(path).read_text())
    if not isinstance(dims, dict):
        raise ValueError(f'{path}: not a mapping of dimensions')
    return urdf_from_dims(dims)
