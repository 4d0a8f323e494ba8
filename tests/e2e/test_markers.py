"""The markers (cop_balance/markers): the scene against the URDF's own forward kinematics, and a
run's bag - markers at >= 20 Hz drawing the recorded sample, the CoP marker at the recorded
/cop/measured, the external force the sim reports, DELETEALL first - and bad descriptions."""

from pathlib import Path
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from cop_balance_msgs_py.description import load_file
from cop_balance_tools.reports.scene import scene

from robots import ROBOT, URDF

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / 'config' / 'robots'
COP_BALANCE = str(ROOT / '.venv' / 'bin' / 'cop-balance')


class UrdfChain:
    """Forward kinematics straight from the URDF's joint origins and axes (4x4 transforms),
    independent of the description module: child = parent * T(origin) * R_axis(q)."""

    def __init__(self, path) -> None:
        root = ET.parse(path).getroot()
        self.joints = {}
        for j in root.findall('joint'):
            o = j.find('origin')
            xyz = [float(v) for v in (o.get('xyz', '0 0 0') if o is not None else '0 0 0')
                   .split()]
            rpy = [float(v) for v in (o.get('rpy', '0 0 0') if o is not None else '0 0 0')
                   .split()]
            axis = [float(v) for v in j.find('axis').get('xyz').split()]
            self.joints[j.get('name')] = (np.array(xyz), rpy[1], np.array(axis))
        control = root.find('ros2_control')
        self.q0 = {}
        for j in control.findall('joint'):
            for si in j.findall('state_interface'):
                for p in si.findall('param'):
                    if si.get('name') == 'position' and p.get('name') == 'initial_value':
                        self.q0[j.get('name')] = float(p.text)

    @staticmethod
    def _rot_y(a: float) -> np.ndarray:
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])

    def T(self, joint: str, q: float) -> np.ndarray:
        xyz, pitch, axis = self.joints[joint]
        t = np.eye(4)
        t[:3, 3] = xyz
        return t @ self._rot_y(pitch) @ self._rot_y(axis[1] * q)

    def points(self, robot, q):
        """Ankles and hips in the world (feet flat, ankles at -/+ x_f with x_f of the
        initial posture): each leg frame is its foot frame times the inverse ankle joint."""
        ra, rh, lh, la = robot.joint_names
        # x_f: the ankles at the initial posture, the pelvis at the origin.
        r0 = self.T(rh, self.q0[rh]) @ self.T(ra, self.q0[ra])
        l0 = self.T(lh, self.q0[lh]) @ self.T(la, self.q0[la])
        x_f = 0.5 * (l0[0, 3] - r0[0, 3])
        out = {}
        for side, ankle, x, qa in (('right', ra, -x_f, q[0]), ('left', la, x_f, q[3])):
            foot = np.eye(4)
            foot[0, 3] = x
            leg = foot @ np.linalg.inv(self.T(ankle, qa))
            out[f'{side}_ankle'] = foot[:3, 3]
            out[f'{side}_hip'] = leg[:3, 3]
        return out


@pytest.mark.parametrize('urdf', [URDF, ROBOTS / 'servo_biped.urdf',
                                  ROBOTS / 'heavy_biped.urdf'])
def test_scene_is_the_urdf_forward_kinematics(urdf):
    robot = load_file(urdf)
    chain = UrdfChain(urdf)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = np.array(robot.initial_q) + rng.uniform(-0.3, 0.3, 4)
        sc = scene(robot, q, [10.0, 12.0, 14.0, 16.0])
        p = chain.points(robot, q)
        expected = [p['right_ankle'], p['right_hip'], p['right_hip'], p['left_hip'],
                    p['left_hip'], p['left_ankle']]
        got = [pt for seg in sc.segments for pt in seg]
        np.testing.assert_allclose(got, expected, atol=1e-12)
    # Eq. (18) at the cells: sum F x / sum F with the cells at x_f +/- l_f.
    x_o, x_i = robot.x_f + robot.l_f, robot.x_f - robot.l_f
    F = np.array([10.0, 12.0, 14.0, 16.0])
    assert sc.P_cop == pytest.approx(F @ [-x_o, -x_i, x_i, x_o] / F.sum(), abs=1e-15)
    assert scene(robot, q, [0.0] * 4).P_cop is None


def test_a_run_records_markers_that_draw_each_recorded_sample(tmp_path):
    # The paper's F_x = 0.1 M g case for 3 s through the nodes: the bag holds the robot's
    # description, the external force and the markers.
    from rclpy.serialization import deserialize_message
    from geometry_msgs.msg import PointStamped
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import Marker, MarkerArray
    from cop_balance_tools.bags.bag import read_messages
    out = tmp_path / 'run'
    p = subprocess.run([COP_BALANCE, 'run', '--duration', '3', '--quiet', '--out', str(out),
                        '--params-file', str(ROOT / 'config' / 'fx_0.1Mg.yaml')], cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    msgs = {}
    types = {'/cop_balance/markers': MarkerArray, '/joint_states': JointState,
             '/cop/measured': PointStamped}
    for topic, _, _, data in read_messages(out / 'bag', list(types) + [
            '/robot_description', '/sim/external_force']):
        msgs.setdefault(topic, []).append(deserialize_message(data, types[topic])
                                          if topic in types else data)
    assert len(msgs['/robot_description']) == 1 and len(msgs['/sim/external_force']) == 1

    def ns(stamp):
        return stamp.sec * 10**9 + stamp.nanosec
    joints = {ns(m.header.stamp): m for m in msgs['/joint_states']}
    cop = {ns(m.header.stamp): m.point.x for m in msgs['/cop/measured']}
    markers = msgs['/cop_balance/markers']
    stamps = [ns(a.markers[-1].header.stamp) for a in markers]
    # >= 20 Hz over the 3 s (30 Hz asked: one per 1/30 s of sim time).
    assert len(markers) >= 20 * 3 and np.all(np.diff(stamps) > 0)
    assert markers[0].markers[0].action == Marker.DELETEALL
    assert not any(m.action == Marker.DELETEALL for a in markers[1:] for m in a.markers)
    chain = UrdfChain(URDF)
    worst = 0.0
    # The external force is latched once before the sim starts; the markers node's reader of it
    # is matched by discovery on its own, so the first markers may come before it (drawn as a
    # DELETE: nothing known yet, seen once in a fresh-clone run). Once it is there, every
    # marker draws it, from the first 0.5 s on (30 markers a second).
    ext_from = next(i for i, a in enumerate(markers)
                    if any(m.id == 4 and m.action == Marker.ADD for m in a.markers))
    assert ext_from <= 15, ext_from
    for i, a in enumerate(markers):
        by_id = {m.id: m for m in a.markers if m.action != Marker.DELETEALL}
        stamp = ns(by_id[0].header.stamp)
        assert all(m.header.frame_id == 'world' for m in by_id.values())
        # Every message draws the robot: links, two feet, polygon, four force arrows, the
        # measured CoP and the external force (set for the whole run).
        assert {0, 1, 2, 4, 10, 11, 20, 21, 22, 23} <= set(by_id)
        assert by_id[2].action == Marker.ADD and (by_id[4].action == Marker.ADD or i < ext_from)
        js = joints[stamp]
        q = [js.position[list(js.name).index(j)] for j in ROBOT.joint_names]
        p = chain.points(ROBOT, q)
        expected = [p['right_ankle'], p['right_hip'], p['right_hip'], p['left_hip'],
                    p['left_hip'], p['left_ankle']]
        got = [(pt.x, pt.y, pt.z) for pt in by_id[0].points]
        worst = max(worst, float(np.max(np.abs(np.subtract(got, expected)))))
        assert by_id[2].pose.position.x == pytest.approx(cop[stamp], abs=1e-9)
        if i < ext_from:
            continue
        # The external force arrow: 2.4525 N to the left from the body CoG.
        ext = by_id[4].points
        assert ext[1].x - ext[0].x == pytest.approx(0.006 * 2.4525) and ext[1].z == ext[0].z
    print(f'largest link end point difference {worst:.3g} m over {len(markers)} markers')
    assert worst < 1e-3, worst              # 1 mm asked; measured 1.1e-16 m (rounding)


def test_an_unusable_description_is_a_clear_error():
    p = subprocess.run([str(ROOT / '.venv' / 'bin' / 'markers_node'), '--ros-args', '-p',
                        'robot_description:=<robot name="x"/>'], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 2 and 'error:' in p.stderr, p.stdout + p.stderr


def test_the_foxglove_layout_shows_contract_topics():
    # config/foxglove_layout.json (Foxglove's layout format: a mosaic of panel ids, each
    # configured in configById): every panel placed once, the 3D panel on the markers in the
    # world frame, the plots on fields the contract defines (phi and tau_phi are the state's
    # first entry: contract.STATE_JOINT_PHI), the diagnostics on /diagnostics.
    import json
    import re
    from cop_balance_msgs_py import plant_streams, STATE_JOINT_PHI, TOPIC_TYPES
    layout = json.loads((ROOT / 'config' / 'foxglove_layout.json').read_text())
    panels = layout['configById']

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node['first']) + \
            leaves(node['second'])
    assert sorted(leaves(layout['layout'])) == sorted(panels)
    three_d = panels['3D!robot']
    assert three_d['followTf'] == 'world' and list(three_d['topics']) == ['/cop_balance/markers']
    assert panels['DiagnosticSummary!diag']['topicToRender'] == '/diagnostics'
    paths = [p['value'] for k, c in panels.items() if k.startswith('Plot!') for p in c['paths']]
    assert paths
    for path in paths:
        topic = re.match(r'(/[\w/]+)\.', path).group(1)
        assert topic in TOPIC_TYPES, path
    assert plant_streams('double_support').state_names[0] == STATE_JOINT_PHI
    assert {'/cop_balance_controller/state.position[0]',
            '/cop_balance_controller/state.effort[0]', '/cop/desired.point.x',
            '/cop/measured.point.x'} == set(paths)
