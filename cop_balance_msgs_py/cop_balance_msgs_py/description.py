"""The robot description (URDF) as the single source of a robot's dimensions (no rclpy, no numpy).

Sim, controller, reduced model, gain design and reports all read the robot from its URDF - the
text the sim publishes on ``robot_description`` - through :func:`load`. A description the
system cannot use raises :class:`DescriptionError` naming what is wrong.

What is read (SI units, the planar x-z view of the model; every joint turns about the sagittal
y axis):

* double support (:class:`BipedDescription`): the root link is the body (pelvis); it has two
  revolute children, the hips (the right one at negative x); each leg link has one revolute
  child, the ankle, whose child link is the foot. L = |hip-to-ankle offset|, l_B = half the hip
  distance, l = ankle to the leg's CoG, masses and inertias (i_yy) from ``<inertial>``, effort
  limits from ``<limit effort>``;
* upright (:class:`UprightDescription`): the root link is the foot, one revolute child joint
  carries the body; L = ankle to the body's CoG, I = i_yy + M L^2 about the ankle;
* the initial posture: ``<ros2_control>`` joints' ``<state_interface name="position">``
  ``<param name="initial_value">`` (0 when absent), as ros2_control's hardware components take
  it; the double-support robot must stand with level hips and flat feet there;
* the load cells: ``<ros2_control>`` sensors ``<corner>_load_cell`` (the contract's corners;
  ``<corner>`` alone, as earlier descriptions name them, is read the same), each with
  ``<param name="frame_id">`` (its foot link) and ``<param name="x">`` (lateral, resp.
  sagittal position in the foot frame [m]); without them, the cells sit at the side (heel /
  toe) edges of the foot's collision box.

Joint signs and zero offsets: a joint with axis (0, s, 0) and an origin pitch p turns its child
by p + s q about +y, and the paper's angles (contract.py) follow from the link geometry.
"""

from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Dict, List, Optional, Tuple
import xml.etree.ElementTree as ET

from cop_balance_msgs_py.contract import cell_cop  # noqa: F401 (its users import it from here)
from cop_balance_msgs_py.contract import (CORNER_NAMES, G, load_cell, PLANT_DOUBLE_SUPPORT,
                                          PLANT_UPRIGHT, UPRIGHT_CORNER_NAMES)

#: Tolerances of the posture checks [rad] and [m].
ANGLE_TOL = 1e-4
LENGTH_TOL = 1e-4


class DescriptionError(ValueError):
    """A robot description the system cannot use; the message names what is wrong."""


@dataclass(frozen=True)
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    xyz: Tuple[float, float, float]
    pitch: float
    sign: float
    effort: float


@dataclass(frozen=True)
class _Link:
    name: str
    mass: float
    com: Tuple[float, float, float]
    i_yy: float
    box: Optional[Tuple[float, float, float]]     # collision box size
    box_origin: Tuple[float, float, float]


@dataclass(frozen=True)
class BipedDescription:
    """The frontal five-link biped of sections 3-4, as its URDF gives it (SI units)."""

    name: str
    joint_names: Tuple[str, str, str, str]   # right ankle, right hip, left hip, left ankle
    joint_sign: Tuple[float, float, float, float]     # theta = sign * q + offset (contract)
    joint_offset: Tuple[float, float, float, float]
    initial_q: Tuple[float, float, float, float]      # URDF joint angles at the start [rad]
    effort_limits: Tuple[float, float, float, float]  # [N m], joint_names order
    foot_links: Tuple[str, str]                       # right, left
    cell_x: Tuple[float, float, float, float]  # RO, RI, LI, LO lateral cell offsets in the
    #                                            foot frames [m]
    M: float           # body mass [kg]
    m: float           # each leg's mass [kg]
    m_f: float         # each foot's mass [kg]
    L: float           # ankle to hip [m]
    l: float           # ankle to the leg's CoG [m]
    l_B: float         # half the hip distance [m]
    l_f: float         # ankle to a foot's side edge load cell [m]
    I_B: float         # body inertia about its CoG [kg m^2]
    I_leg: float       # leg inertia about its CoG [kg m^2]
    foot_com_height: float   # [m]
    theta_A0: float    # initial ankle angle [rad]
    x_f: float         # ankle distance from the midpoint of the ankles [m]
    hip_height: float  # hips above the ankles at the initial posture [m]
    plant: str = PLANT_DOUBLE_SUPPORT
    #: the feet's collision boxes (right, left): (size, centre in the foot frame) [m], or None
    foot_boxes: Tuple[Optional[Tuple[Tuple[float, float, float], Tuple[float, float, float]]],
                      ...] = (None, None)
    text: str = field(default='', repr=False, compare=False)

    @property
    def total_mass(self) -> float:
        return self.M + 2.0 * self.m + 2.0 * self.m_f

    @property
    def weight(self) -> float:
        """[N]"""
        return self.total_mass * G

    @property
    def support_half_width(self) -> float:
        """x_f + l_f: the support polygon's half width [m]."""
        return self.x_f + self.l_f

    @property
    def cell_world_x(self) -> Tuple[float, float, float, float]:
        """Lateral positions of the load cells with both feet flat at -/+ x_f [m] (RO, RI,
        LI, LO): the x of eq. (18)."""
        ro, ri, li, lo = self.cell_x
        return (-self.x_f + ro, -self.x_f + ri, self.x_f + li, self.x_f + lo)

    @property
    def height(self) -> float:
        """The length that sets the robot's time constant sqrt(L / g) [m]."""
        return self.L

    def summary(self) -> str:
        return (f'{self.name}: M = {self.M:g} kg, m = {self.m:g} kg, m_f = {self.m_f:g} kg, '
                f'L = {self.L:g} m, l = {self.l:g} m, l_B = {self.l_B:g} m, l_f = {self.l_f:g} m,'
                f' theta_A0 = {self.theta_A0:g} rad, x_f = {self.x_f:.7g} m, '
                f'total {self.total_mass:g} kg')


@dataclass(frozen=True)
class UprightDescription:
    """The sagittal body on one foot of section 2, as its URDF gives it (SI units)."""

    name: str
    joint_names: Tuple[str]
    initial_q: Tuple[float]
    effort_limits: Tuple[float]
    cell_x: Tuple[float, float]   # heel, toe sagittal offsets in the foot frame [m]
    M: float          # body mass [kg]
    m: float          # foot mass [kg]
    L: float          # ankle to the body's CoG [m]
    I: float          # body inertia about the ankle [kg m^2]
    l: float          # ankle to heel / toe [m]
    foot_links: Tuple[str] = ('foot',)   # the foot link (the root), the cells' frame
    plant: str = PLANT_UPRIGHT
    text: str = field(default='', repr=False, compare=False)

    @property
    def total_mass(self) -> float:
        return self.M + self.m

    @property
    def weight(self) -> float:
        return self.total_mass * G

    @property
    def support_half_width(self) -> float:
        return self.l

    @property
    def height(self) -> float:
        return self.L

    @property
    def cell_world_x(self) -> Tuple[float, float]:
        """Sagittal positions of the heel and toe cells from the ankle [m]: the x of eq. (14)."""
        return self.cell_x

    def summary(self) -> str:
        return (f'{self.name}: M = {self.M:g} kg, m = {self.m:g} kg, L = {self.L:g} m, '
                f'I = {self.I:g} kg m^2, l = {self.l:g} m, total {self.total_mass:g} kg')


def _floats(text: Optional[str], n: int, what: str) -> Tuple[float, ...]:
    if text is None:
        return (0.0,) * n
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError:
        raise DescriptionError(f'{what}: {text!r} is not {n} numbers') from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise DescriptionError(f'{what}: {text!r} is not {n} finite numbers')
    return values


def _parse(text: str):
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise DescriptionError(f'robot description is not valid XML ({exc})') from None
    if root.tag != 'robot':
        raise DescriptionError(f'robot description: root element <{root.tag}>, not <robot>')
    links: Dict[str, _Link] = {}
    for el in root.findall('link'):
        name = el.get('name')
        inertial = el.find('inertial')
        mass, com, i_yy = 0.0, (0.0, 0.0, 0.0), 0.0
        if inertial is not None:
            m_el, o_el, i_el = (inertial.find(t) for t in ('mass', 'origin', 'inertia'))
            mass = _floats(m_el.get('value') if m_el is not None else None, 1,
                           f'link {name} mass')[0]
            com = _floats(o_el.get('xyz') if o_el is not None else None, 3,
                          f'link {name} inertial origin')
            i_yy = _floats(i_el.get('iyy') if i_el is not None else None, 1,
                           f'link {name} inertia iyy')[0]
        box, box_origin = None, (0.0, 0.0, 0.0)
        coll = el.find('collision')
        if coll is not None and coll.find('geometry/box') is not None:
            box = _floats(coll.find('geometry/box').get('size'), 3, f'link {name} box size')
            o_el = coll.find('origin')
            box_origin = _floats(o_el.get('xyz') if o_el is not None else None, 3,
                                 f'link {name} collision origin')
        links[name] = _Link(name, mass, com, i_yy, box, box_origin)
    joints: Dict[str, _Joint] = {}
    for el in root.findall('joint'):
        name, jtype = el.get('name'), el.get('type')
        parent = el.find('parent').get('link') if el.find('parent') is not None else None
        child = el.find('child').get('link') if el.find('child') is not None else None
        o_el = el.find('origin')
        xyz = _floats(o_el.get('xyz') if o_el is not None else None, 3, f'joint {name} origin')
        rpy = _floats(o_el.get('rpy') if o_el is not None else None, 3, f'joint {name} rpy')
        sign, effort = 0.0, 0.0
        if jtype in ('revolute', 'continuous'):
            axis = _floats(el.find('axis').get('xyz') if el.find('axis') is not None
                           else '1 0 0', 3, f'joint {name} axis')
            if abs(abs(axis[1]) - 1.0) > 1e-9 or abs(axis[0]) > 1e-9 or abs(axis[2]) > 1e-9:
                raise DescriptionError(
                    f'joint {name}: axis {" ".join(f"{a:g}" for a in axis)} is not the '
                    'sagittal axis (0 1 0) or (0 -1 0) the planar model needs')
            sign = math.copysign(1.0, axis[1])
            lim = el.find('limit')
            effort = _floats(lim.get('effort') if lim is not None else None, 1,
                             f'joint {name} effort limit')[0]
            if effort <= 0.0:
                raise DescriptionError(f'joint {name}: effort limit {effort:g} N m must be > 0 '
                                       '(<limit effort=...>)')
        if abs(rpy[0]) > 1e-12 or abs(rpy[2]) > 1e-12:
            raise DescriptionError(f'joint {name}: origin rpy {rpy} turns about another axis '
                                   'than y (the model is planar)')
        joints[name] = _Joint(name, jtype, parent, child, xyz, rpy[1], sign, effort)
    control = _ros2_control(root)
    return root.get('name', 'robot'), links, joints, control


def _ros2_control(root) -> Dict[str, Dict[str, str]]:
    """{joint name: {'initial_value': ...}, sensor name: {param: value}} of <ros2_control>."""
    out: Dict[str, Dict[str, str]] = {}
    for rc in root.findall('ros2_control'):
        for j in rc.findall('joint'):
            d = out.setdefault(j.get('name'), {})
            for si in j.findall('state_interface'):
                if si.get('name') == 'position':
                    for prm in si.findall('param'):
                        if prm.get('name') == 'initial_value':
                            d['initial_value'] = (prm.text or '').strip()
        for s in rc.findall('sensor'):
            d = out.setdefault(s.get('name'), {})
            for prm in s.findall('param'):
                d[prm.get('name')] = (prm.text or '').strip()
    return out


def _initial(control, joint: str) -> float:
    text = control.get(joint, {}).get('initial_value')
    return _floats(text, 1, f'joint {joint} initial_value')[0] if text else 0.0


def _revolute_children(joints, link: str) -> List[_Joint]:
    return [j for j in joints.values()
            if j.parent == link and j.type in ('revolute', 'continuous')]


def _one_joint(joints, links, link: str, what: str, role: str, child: str) -> _Joint:
    """The single revolute child joint of ``link`` (``what``: how the error names the link,
    ``role``: the joint it should be), whose child link (``child``) exists."""
    kids = _revolute_children(joints, link)
    if len(kids) != 1:
        raise DescriptionError(f'{what} {link}: {len(kids)} revolute child joints, need one '
                               f'{role}')
    if kids[0].child not in links:
        raise DescriptionError(f'joint {kids[0].name}: {child} link {kids[0].child} missing')
    return kids[0]


def _root(links, joints) -> str:
    children = {j.child for j in joints.values()}
    parents = {j.parent for j in joints.values()}
    roots = [n for n in links if n not in children]
    loose = [n for n in roots if n not in parents]
    if loose and len(roots) > 1:
        raise DescriptionError(f'links {loose} are attached by no joint (a joint missing?)')
    if len(roots) != 1:
        raise DescriptionError(f'robot description: {len(roots)} root links {roots}, need one')
    return roots[0]


def _positive(links, names, what_inertia=True) -> None:
    for n in names:
        link = links[n]
        if not link.mass > 0.0:
            raise DescriptionError(f'link {n}: mass {link.mass:g} kg must be > 0')
        if what_inertia and not link.i_yy > 0.0:
            raise DescriptionError(f'link {n}: inertia iyy {link.i_yy:g} kg m^2 must be > 0')


def _cells(control, links, foot: str, corners, first_sign: float) -> Tuple[float, ...]:
    """Offsets of the load cells of ``corners`` on ``foot`` [m] (x of the foot frame; see
    the module docstring); without sensors the first sits at the box edge on the
    ``first_sign`` side of x, the second at the other."""
    # The sensors' names: the load cells' (``<corner>_load_cell``); the corner alone in
    # descriptions written before (the shipped bags hold some) means the same.
    given = [control.get(load_cell(c), control.get(c)) for c in corners]
    if all(g is not None for g in given):
        out = []
        for c, g in zip(corners, given):
            if g.get('frame_id') != foot:
                raise DescriptionError(f'load cell {c}: frame_id {g.get("frame_id")!r}, '
                                       f'expected the foot link {foot!r}')
            out.append(_floats(g.get('x'), 1, f'load cell {c} x')[0])
        return tuple(out)
    if any(g is not None for g in given):
        raise DescriptionError(f'load cells: {[load_cell(c) for c in corners]} need a <sensor> '
                               'each in <ros2_control>')
    link = links[foot]
    if link.box is None:
        raise DescriptionError(f'foot link {foot}: no collision box and no load-cell sensors '
                               'to place the load cells')
    half = 0.5 * link.box[0]
    c = link.box_origin[0]
    return (c + first_sign * half, c - first_sign * half)


def _rot(a: float, x: float, z: float) -> Tuple[float, float]:
    """A rotation by a about +y applied to (x, z) (x' = x cos a + z sin a)."""
    return x * math.cos(a) + z * math.sin(a), -x * math.sin(a) + z * math.cos(a)


def load(text: str, plant: Optional[str] = None):
    """The description of the robot in the URDF ``text``: a :class:`BipedDescription` or an
    :class:`UprightDescription` (by its structure; ``plant`` requires one)."""
    name, links, joints, control = _parse(text)
    root = _root(links, joints)
    n_rev = len([j for j in joints.values() if j.type in ('revolute', 'continuous')])
    found = PLANT_UPRIGHT if n_rev == 1 else PLANT_DOUBLE_SUPPORT
    if plant is not None and plant != found:
        need = {PLANT_UPRIGHT: 1, PLANT_DOUBLE_SUPPORT: 4}[plant]
        raise DescriptionError(f'robot {name}: {n_rev} revolute joints, the {plant} model needs '
                               f'{need}')
    if found == PLANT_UPRIGHT:
        return _upright(name, links, joints, control, root, text)
    return _biped(name, links, joints, control, root, text)


def load_file(path) -> object:
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise DescriptionError(f'cannot read robot description {p}: {exc}') from None
    return load(text)


def _biped(name, links, joints, control, root, text) -> BipedDescription:
    hips = _revolute_children(joints, root)
    if len(hips) != 2:
        raise DescriptionError(f'body link {root}: {len(hips)} revolute child joints, the '
                               'double-support model needs two hips')
    hips.sort(key=lambda j: j.xyz[0])      # right hip at negative x
    chain = []
    for hip, side in zip(hips, ('right', 'left')):
        if hip.child not in links:
            raise DescriptionError(f'joint {hip.name}: child link {hip.child} missing')
        chain.append((hip, _one_joint(joints, links, hip.child, f'{side} leg link',
                                      'ankle joint', 'foot')))
    (rh, ra), (lh, la) = chain
    if abs(rh.xyz[0] + lh.xyz[0]) > LENGTH_TOL or rh.xyz[0] >= 0.0:
        raise DescriptionError(f'hips {rh.name}, {lh.name} at x = {rh.xyz[0]:g}, {lh.xyz[0]:g} m:'
                               ' need one on each side, symmetric about the body')
    if abs(rh.xyz[2] - lh.xyz[2]) > LENGTH_TOL:
        raise DescriptionError(f'hips not level: {rh.name} at z = {rh.xyz[2]:g} m, {lh.name} at '
                               f'z = {lh.xyz[2]:g} m in the body frame')
    body, legs, feet = links[root], (links[rh.child], links[lh.child]), (links[ra.child],
                                                                         links[la.child])
    _positive(links, [root, rh.child, lh.child])
    _positive(links, [ra.child, la.child], what_inertia=False)
    if abs(body.com[0]) > LENGTH_TOL or abs(body.com[2] - rh.xyz[2]) > LENGTH_TOL:
        raise DescriptionError(f'body link {root}: CoG at {body.com}, the model needs it at the '
                               'middle of the hip line')
    q0 = tuple(_initial(control, j.name) for j in (ra, rh, lh, la))
    L_side, l_side, gamma = [], [], []
    for hip, ankle, leg in ((rh, ra, legs[0]), (lh, la, legs[1])):
        ax, az = ankle.xyz[0], ankle.xyz[2]
        L = math.hypot(ax, az)
        if L <= LENGTH_TOL:
            raise DescriptionError(f'joint {ankle.name}: at the hip (leg length {L:g} m)')
        # The leg's CoG must lie on the hip-ankle line (the reduced model's rod).
        cx, cz = leg.com[0], leg.com[2]
        cross = (ax * cz - az * cx) / L
        if abs(cross) > LENGTH_TOL:
            raise DescriptionError(f'leg link {leg.name}: CoG {cross:g} m off the hip-ankle line')
        L_side.append(L)
        l_side.append(math.hypot(ax - cx, az - cz))
        gamma.append(math.atan2(-ax, -az))     # leg line angle at zero rotation
    if abs(L_side[0] - L_side[1]) > LENGTH_TOL or abs(l_side[0] - l_side[1]) > LENGTH_TOL \
            or abs(legs[0].mass - legs[1].mass) > 1e-9 or \
            abs(feet[0].mass - feet[1].mass) > 1e-9:
        raise DescriptionError('legs or feet differ between the sides; the model is symmetric')
    # Rotations (about +y) of the legs and feet at the initial posture, in the body frame.
    rot_h = (rh.pitch + rh.sign * q0[1], lh.pitch + lh.sign * q0[2])
    rot_f = (rot_h[0] + ra.pitch + ra.sign * q0[0], rot_h[1] + la.pitch + la.sign * q0[3])
    for foot, r in zip(feet, rot_f):
        if abs(math.remainder(r, 2 * math.pi)) > ANGLE_TOL:
            raise DescriptionError(f'feet not flat: foot {foot.name} turned {r:.6g} rad against '
                                   'the hip line at the initial posture')
    ankles = []
    for hip, ankle, rh_ in ((rh, ra, rot_h[0]), (lh, la, rot_h[1])):
        dx, dz = _rot(rh_, ankle.xyz[0], ankle.xyz[2])
        ankles.append((hip.xyz[0] + dx, hip.xyz[2] + dz))
    if abs(ankles[0][1] - ankles[1][1]) > LENGTH_TOL:
        raise DescriptionError(f'hips not level at the initial posture: the ankles are '
                               f'{ankles[0][1]:.6g} and {ankles[1][1]:.6g} m below the hip line')
    x_f = 0.5 * (ankles[1][0] - ankles[0][0])
    theta_RA = gamma[0] + rot_h[0]
    theta_LA = -(gamma[1] + rot_h[1])
    if abs(theta_RA - theta_LA) > ANGLE_TOL:
        raise DescriptionError(f'initial posture not symmetric: ankle angles {theta_RA:.6g}, '
                               f'{theta_LA:.6g} rad')
    cells_r = _cells(control, links, ra.child, CORNER_NAMES[:2], -1.0)
    cells_l = _cells(control, links, la.child, CORNER_NAMES[3:1:-1], 1.0)
    # Outer right cell at -x, outer left at +x, each pair symmetric about its ankle.
    ro, ri = cells_r
    lo, li = cells_l
    for what, outer, inner in (('right', -ro, ri), ('left', lo, -li)):
        if outer + inner <= 0.0:
            raise DescriptionError(f'{what} foot load cells: spacing {outer + inner:g} m must be '
                                   '> 0 (outer cell outside, inner cell inside the ankle)')
        if abs(outer - inner) > LENGTH_TOL:
            raise DescriptionError(f'{what} foot load cells at {outer:g} and {inner:g} m from the '
                                   'ankle: eq. (18) needs them symmetric about it')
    l_f = 0.25 * (-ro + ri + lo - li)
    for foot in feet:
        foot_ok = foot.box is None or foot.box_origin[2] - 0.5 * foot.box[2] > -LENGTH_TOL
        if not foot_ok:
            raise DescriptionError(f'foot {foot.name}: sole below the ankle; the model has the '
                                   'ankle at sole height')
    return BipedDescription(
        name=name, joint_names=(ra.name, rh.name, lh.name, la.name),
        joint_sign=(-ra.sign, rh.sign, -lh.sign, la.sign),
        joint_offset=(gamma[0] - ra.pitch, math.pi / 2 + gamma[0] + rh.pitch,
                      math.pi / 2 - gamma[1] - lh.pitch, la.pitch - gamma[1]),
        initial_q=q0, effort_limits=(ra.effort, rh.effort, lh.effort, la.effort),
        foot_links=(ra.child, la.child), cell_x=(ro, ri, li, lo),
        M=body.mass, m=legs[0].mass, m_f=feet[0].mass, L=L_side[0], l=l_side[0],
        l_B=0.5 * (lh.xyz[0] - rh.xyz[0]), l_f=l_f, I_B=body.i_yy, I_leg=legs[0].i_yy,
        foot_com_height=feet[0].com[2], theta_A0=theta_RA, x_f=x_f,
        hip_height=-ankles[0][1],
        foot_boxes=tuple(None if f.box is None else (f.box, f.box_origin) for f in feet),
        text=text)


def _upright(name, links, joints, control, root, text) -> UprightDescription:
    ankle = _one_joint(joints, links, root, 'foot link', 'ankle (the upright model)', 'body')
    if ankle.sign != 1.0 or abs(ankle.pitch) > 1e-12:
        raise DescriptionError(f'joint {ankle.name}: the upright model needs axis (0 1 0) and '
                               'no origin pitch (theta = the joint angle)')
    foot, body = links[root], links[ankle.child]
    _positive(links, [ankle.child])
    _positive(links, [root], what_inertia=False)
    cx, cz = body.com[0], body.com[2]
    if abs(cx) > LENGTH_TOL or cz <= 0.0:
        raise DescriptionError(f'body link {body.name}: CoG at {body.com}, the model needs it '
                               'straight above the ankle at theta = 0')
    heel, toe = _cells(control, links, root, UPRIGHT_CORNER_NAMES, -1.0)
    if toe - heel <= 0.0:
        raise DescriptionError(f'heel and toe load cells: spacing {toe - heel:g} m must be > 0')
    if abs(toe + heel) > LENGTH_TOL:
        raise DescriptionError(f'heel and toe load cells at {heel:g}, {toe:g} m: eq. (14) needs '
                               'them symmetric about the ankle')
    return UprightDescription(
        name=name, joint_names=(ankle.name,), initial_q=(_initial(control, ankle.name),),
        effort_limits=(ankle.effort,), cell_x=(heel, toe), M=body.mass, m=foot.mass,
        L=cz, I=body.i_yy + body.mass * cz * cz, l=0.5 * (toe - heel), foot_links=(root,),
        text=text)
