"""`cop-balance animate`: the frontal view drawn from a bag's joint angles, one frame per
speed/fps of bag time."""

from pathlib import Path
import subprocess

import numpy as np
import pytest

from cop_balance_controller.model import bodies, configuration
from cop_balance_tools.reports.scene import frontal_points

from robots import MODEL, ROBOT

ROOT = Path(__file__).resolve().parents[2]
COP_BALANCE = str(ROOT / '.venv' / 'bin' / 'cop-balance')


@pytest.mark.parametrize('phi', [0.0, 0.12, -0.2])
def test_frontal_points_are_the_models_chain(phi):
    # The drawn hips from the joint positions of the closed-chain posture phi: their midpoint
    # is the model's body CoG (model.bodies), their distance the hip line 2 l_B.
    th = configuration(MODEL, phi)
    q = [(t - o) / s for t, s, o in zip(th, ROBOT.joint_sign, ROBOT.joint_offset)]
    p = frontal_points(ROBOT, q)
    mid = 0.5 * (np.array(p['right_hip']) + np.array(p['left_hip']))
    np.testing.assert_allclose(mid, bodies(MODEL, phi)[0][0], atol=1e-9)
    assert np.hypot(*np.subtract(p['left_hip'], p['right_hip'])) == pytest.approx(2 * ROBOT.l_B)


def test_animation_has_one_frame_per_speed_over_fps(tmp_path):
    from PIL import Image
    for fps, speed, frames in ((10, 1.0, 101), (10, 2.0, 51)):
        out = tmp_path / f'robot_{speed}.gif'
        p = subprocess.run([COP_BALANCE, 'animate', 'bags/paper_fx0', '-o', str(out), '--fps',
                            str(fps), '--speed', str(speed)], cwd=ROOT, capture_output=True,
                           text=True, timeout=300)
        assert p.returncode == 0, p.stdout + p.stderr
        with Image.open(out) as im:
            assert im.n_frames == frames
            assert im.info['duration'] == 100          # ms: 1 / fps
        assert f'{frames} frames of 10.000 s' in p.stdout


def test_animate_refuses_what_it_cannot_write(tmp_path):
    bad = subprocess.run([COP_BALANCE, 'animate', 'bags/paper_fx0', '-o',
                          str(tmp_path / 'robot.avi')], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 1 and '.gif or .mp4' in bad.stderr
    missing = subprocess.run([COP_BALANCE, 'animate', str(tmp_path), '-o',
                              str(tmp_path / 'r.gif')], cwd=ROOT, capture_output=True,
                             text=True, timeout=120)
    assert missing.returncode == 1 and 'not a rosbag2 directory' in missing.stderr


def test_run_prints_a_live_status_line_unless_quiet(tmp_path):
    # Into a pipe the status comes as lines, at most two per second of wall time.
    import re
    import time
    t0 = time.monotonic()
    p = subprocess.run([COP_BALANCE, 'run', '--out', str(tmp_path / 'a'), '--duration', '2'],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    wall = time.monotonic() - t0
    assert p.returncode == 0, p.stdout + p.stderr
    lines = [x for x in p.stdout.splitlines()
             if re.match(r't = +[\d.]+ s .*CoP error +[-+][\d.]+ mm +diagnostics (OK|WARN)', x)]
    assert lines and len(lines) <= 2 * wall + 1, p.stdout
    assert re.search(r'[\d.]+ x real time', p.stdout.split('scenario of')[0])
    q = subprocess.run([COP_BALANCE, 'run', '--out', str(tmp_path / 'b'), '--duration', '1',
                        '--quiet'], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert q.returncode == 0 and 'diagnostics' not in q.stdout.split('scenario of')[0], q.stdout
