"""The loop across two hosts: scripts/two_hosts.sh puts the sim and the control side in two
network namespaces joined by a veth pair (needs root); the loop closes over the link and the
bag written on the control side is complete."""

import json
import os
from pathlib import Path
import re
import shutil
import subprocess
import warnings

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_loop_closes_across_two_network_namespaces(tmp_path):
    if os.geteuid() != 0 or not shutil.which('ip'):
        warnings.warn('test_loop_closes_across_two_network_namespaces DID NOT RUN: it needs '
                      'root and iproute2 for ip netns')
        pytest.skip('needs root and iproute2 (ip netns): the two-host loop was NOT tested')
    out = tmp_path / 'two_hosts'
    p = subprocess.run([str(ROOT / 'scripts' / 'two_hosts.sh'), str(out), '6'], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    m = json.loads((out / 'metrics.json').read_text())
    # Lockstep over the link: the control side ran until the sim's stamps had advanced 6 s
    # from the schedule's start (the trajectory's first desired CoP; the sim streams from the
    # controller's start, a node start-up earlier, and stalls once the controller stops);
    # every sample in the bag has its four corner forces and a command for it (the
    # controller's state; the sample the controller was answering when it stopped may have
    # none, nor be among the analysed).
    from cop_balance_tools.reports.analysis import load_series
    s = load_series(out / 'bag')
    scheduled = int(np.sum(s['t_force'] >= s['t_des'][0]))
    # Past the 6 s: what the loop ran between the run's 20 ms polls of the stamps and while the
    # controller took its SIGINT (6100 and 6116 in two runs; the controller stops first).
    assert 6000 <= scheduled <= 6250, (scheduled, m['samples'])
    from cop_balance_tools.bags.bag import bag_info
    counts = {t['topic']: t['count'] for t in bag_info(out / 'bag')['topics']}
    n = counts['/joint_states']
    assert n - 1 <= counts['/cop_balance_controller/state'] <= n
    assert n - 1 <= m['samples'] <= n
    assert all(counts[f'/foot_forces/{c}'] == n for c in ('right_outer', 'right_inner',
                                                          'left_inner', 'left_outer'))
    assert not m['fell'] and m['segments'][1]['settling_time_s'] <= 1.0
    # The messages went over the veth (the namespaces share no loopback, and the script
    # allows UDP only): megabytes of it.
    sent = float(re.search(r'robot computer sent ([\d.]+) MB', p.stdout).group(1))
    assert sent > 5.0, p.stdout
