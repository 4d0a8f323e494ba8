"""An animation of a recorded run: the frontal view of Fig. 1(b) drawn from the bag's joint
angles and load cells (so a hardware bag animates too), with the measured and the desired CoP,
the four corner forces, the sway phi and the time, above the CoP trace.

The links come from the robot description in the bag, placed as the markers place them
(cop_balance_tools.reports.scene).
"""

from pathlib import Path
import time

import numpy as np

from cop_balance_msgs_py import FORCE_ARROW_SCALE as FORCE_SCALE
from cop_balance_tools.reports.scene import frontal_points


def _at(t_s: np.ndarray, values: np.ndarray, t: float):
    """The sample of a series at or before t (the first one before it starts)."""
    i = int(np.searchsorted(t_s, t + 1e-9, side='right')) - 1
    return values[min(max(i, 0), len(values) - 1)]


def animate(bag, path, fps: float = 30.0, speed: float = 1.0, robot_file=None) -> dict:
    """Write the animation of ``bag`` to ``path`` (.gif, or .mp4 with ffmpeg): one frame per
    ``speed / fps`` s of the bag's time. Returns frames, duration and render time."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from cop_balance_tools.reports.analysis import load_series
    path = Path(path)
    if path.suffix not in ('.gif', '.mp4'):
        raise ValueError(f'{path}: the animation is written as .gif or .mp4')
    if not (fps > 0 and speed > 0):
        raise ValueError('--fps and --speed must be > 0')
    import shutil
    if path.suffix == '.mp4' and not shutil.which('ffmpeg'):
        raise ValueError('.mp4 needs ffmpeg, which is not installed here: write a .gif')
    t_start = time.perf_counter()
    s = load_series(bag, robot_file)
    robot = s['robot']
    if s['plant'].name != 'double_support' or s.get('q') is None or not len(s['q']):
        raise ValueError(f'{bag}: animate draws the double-support biped from its joint '
                         'states; this bag has none it can draw')
    t_q, q = s['t_joints'], s['q']
    duration = float(t_q[-1])
    frames = int(np.floor(duration * fps / speed + 1e-9)) + 1
    x_o, x_i = robot.x_f + robot.l_f, robot.x_f - robot.l_f
    cells = np.array(robot.cell_world_x)        # corner x in the world, RO, RI, LI, LO

    fig, (ax, tr) = plt.subplots(2, 1, figsize=(6.4, 6.0), dpi=80,
                                 gridspec_kw={'height_ratios': [3, 1.4]})
    half = 2.2 * x_o
    ax.set_xlim(-half, half)
    ax.set_ylim(-0.1, robot.L + 0.08)
    ax.set_aspect('equal')
    ax.set_xlabel('x [m] (+ left foot)')
    ax.axhline(0.0, color='0.6', lw=1)
    for sign in (-1, 1):                          # the feet, from the inner to the outer cell
        ax.add_patch(plt.Rectangle((min(sign * x_i, sign * x_o), -0.012), 2 * robot.l_f, 0.012,
                                   color='0.35'))
    ax.plot([-x_o, x_o], [-0.018, -0.018], color='tab:green', lw=3, alpha=0.4,
            label='support polygon')
    (legs,) = ax.plot([], [], 'o-', color='tab:blue', lw=4, ms=6, animated=True)
    (pelvis,) = ax.plot([], [], '-', color='tab:blue', lw=7, animated=True)
    (cop,) = ax.plot([], [], 'v', color='tab:red', ms=12, label='CoP (cells)', animated=True)
    (cop_d,) = ax.plot([], [], '^', color='k', ms=9, mfc='none', label='desired CoP',
                       animated=True)
    # Corner forces: a line up from the sole and a head, as long as the force.
    forces = [ax.plot([], [], '-', color='tab:orange', lw=2.5, animated=True)[0]
              for _ in cells]
    (heads,) = ax.plot([], [], '^', color='tab:orange', ms=7, animated=True)
    text = ax.text(0.02, 0.97, '', transform=ax.transAxes, va='top', family='monospace',
                   animated=True)
    ax.legend(loc='upper right', fontsize=7)
    tr.step(s['t_des'], s['P_des'] * 100, where='post', color='k', ls='--', lw=1, label='P_d')
    tr.plot(s['t_cop'], s['P_cop'] * 100, color='tab:red', lw=1, label='P_CoP')
    cursor = tr.axvline(0.0, color='0.3', lw=1, animated=True)
    tr.set_xlim(0.0, duration)
    tr.set_xlabel('t [s]')
    tr.set_ylabel('CoP x [cm]')
    tr.legend(loc='lower right', fontsize=8)
    tr.grid(alpha=0.3)
    fig.tight_layout()

    def draw(k):
        t = k * speed / fps
        p = frontal_points(robot, _at(t_q, q, t))
        legs.set_data([p['right_ankle'][0], p['right_hip'][0], p['left_hip'][0],
                       p['left_ankle'][0]],
                      [p['right_ankle'][1], p['right_hip'][1], p['left_hip'][1],
                       p['left_ankle'][1]])
        pelvis.set_data([p['right_hip'][0], p['left_hip'][0]],
                        [p['right_hip'][1], p['left_hip'][1]])
        F = _at(s['t_force'], s['F'], t)
        for line, x, f in zip(forces, cells, F):
            line.set_data([x, x], [-FORCE_SCALE * f, 0.0])    # pushing the sole up
        heads.set_data(cells, np.zeros(4))
        P = _at(s['t_cop'], s['P_cop'], t) if len(s['t_cop']) else np.nan
        P_d = _at(s['t_des'], s['P_des'], t)
        cop.set_data([P], [0.012])
        cop_d.set_data([P_d], [-0.03])
        phi = _at(s['t_state'], s['coordinate'], t) if len(s['t_state']) else np.nan
        text.set_text(f't = {t:6.3f} s\nphi = {phi:+.4f} rad\nP_CoP = {P * 1e3:+6.1f} mm')
        cursor.set_xdata([t, t])
        return [legs, pelvis, cop, cop_d, text, cursor, heads, *forces]

    # The static parts are drawn once; each frame restores them and draws the moving artists
    # (about 10 ms a frame instead of a full redraw's 150 ms).
    from PIL import Image
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    images = []
    for k in range(frames):
        fig.canvas.restore_region(background)
        for artist in draw(k):
            artist.axes.draw_artist(artist)
        fig.canvas.blit(fig.bbox)
        images.append(Image.frombuffer('RGBA', fig.canvas.get_width_height(),
                                       bytes(fig.canvas.buffer_rgba())).convert(
                                           'P', palette=Image.ADAPTIVE, colors=64))
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == '.gif':
        images[0].save(path, save_all=True, append_images=images[1:],
                       duration=round(1000.0 / fps), loop=0)
    else:
        import shutil
        import subprocess
        w, h = fig.canvas.get_width_height()
        proc = subprocess.Popen([shutil.which('ffmpeg'), '-y', '-loglevel', 'error', '-f',
                                 'rawvideo', '-pix_fmt', 'rgb24', '-s', f'{w}x{h}', '-r',
                                 f'{fps:g}', '-i', '-', '-pix_fmt', 'yuv420p', str(path)],
                                stdin=subprocess.PIPE)
        for im in images:
            proc.stdin.write(im.convert('RGB').tobytes())
        proc.stdin.close()
        if proc.wait() != 0:
            raise RuntimeError(f'ffmpeg failed writing {path}')
    plt.close(fig)
    return {'frames': frames, 'duration_s': duration, 'render_s': time.perf_counter() - t_start}
