"""Every command the manual shows works as written: the README and the ``docs/`` pages it
links, in that order (tests/doc_pages.py).

Their fenced code blocks are of three kinds, by their info string:

* ``sh``: commands for this checkout after ``make demo`` / ``make test``. Every line is run
  here as written, in order, from the repository root, with bash: it must exit 0 and print
  no traceback and no "not found". A line ending in ``&`` starts a node in the background (a
  driver, a controller) for the lines after it; at the end of its block it gets SIGINT and
  must exit 0.
* ``sh full-ros``: commands for a full ROS 2 install (colcon, ``ros2 launch``, ``ros2 param``,
  ``ros2 run``): run with the genuine tools (tests/ros2_cli.py installs them from
  ../shared/ros2-tools), each block as one bash session in order from the repository root,
  the venv standing in for /opt/ros/jazzy and the first block's ``colcon build`` set-up
  sourced for the later ones; a line ending in ``&`` runs in the background until the end of
  its block, then gets SIGINT and must exit 0 (or 2, ros2cli's own code for an interrupted verb
  it runs in-process, such as ``ros2 topic pub``). A block that needs ros2_control or
  ``ros2 bag`` runs with the genuine Jazzy parts (tests/genuine.py: installed, or built from
  ../shared); a block that needs what cannot be had here (rviz2) is not run, and the test says
  so.
* anything else (output, usage synopses, YAML): not commands; no line in them may look like
  one of this checkout's commands (``.venv/bin/...``, ``make ...``), so none hides there.

A ``sh`` block that another test runs itself - it calls ``run_documented`` (tests/doc_pages.py)
with a fragment of one of the block's lines and checks what the commands produced, e.g. the
scenario metrics of a documented run - is left to that test instead of running the scenario
twice.

``make test`` and ``make test-fast`` are the ``sh`` lines not run as such: this suite is their run
(the fast tier a part of it). They are checked with ``make -n`` (what they would run) instead.
"""

from pathlib import Path
import re
import os
import shutil
import signal
import subprocess
import warnings

import pytest

from doc_pages import all_blocks, doc_pages, documented_block, owned_fragments, run_block


ROOT = Path(__file__).resolve().parents[2]
FULL_ROS = ('colcon ', 'source ', 'ros2 ', 'rviz2 ', 'rm -rf out/')
LOCAL = re.compile(r'^(\.venv/bin/|make\b)')


PAGES = doc_pages()
README_BLOCKS = all_blocks()
COMMANDS = [(k, line) for k, (info, lines) in enumerate(README_BLOCKS) if info == 'sh'
            for line in lines if not line.startswith('#')]


def test_blocks_are_marked():
    infos = {info for info, _ in README_BLOCKS}
    assert 'sh' in infos and 'sh full-ros' in infos
    for info, lines in README_BLOCKS:
        if info == 'sh full-ros':
            assert all(line.startswith(FULL_ROS) for line in lines), lines
        elif info != 'sh':
            hidden = [line for line in lines if LOCAL.match(line)]
            assert not hidden, f'commands in a ```{info} block: {hidden}'
    assert len(COMMANDS) >= 20


def test_every_page_is_linked_and_every_link_resolves():
    # A page the README does not link would have its commands run by nobody.
    assert set(PAGES[1:]) == set((ROOT / 'docs').glob('*.md'))
    for page in PAGES:
        for target in re.findall(r'\]\(([^)#:]+)(?:#[^)]*)?\)', page.read_text()):
            assert (page.parent / target).exists(), f'{page.name}: broken link {target}'


def test_readme_reads_in_ten_minutes():
    assert len((ROOT / 'README.md').read_text().splitlines()) <= 250


def test_blocks_other_tests_run_are_in_the_manual_once():
    # A test that runs a block itself (run_documented) names it by a fragment of one line;
    # the fragment must pick exactly one sh block, so the block is neither lost nor run twice.
    owned = owned_fragments()
    assert owned, 'no test runs a block of the manual itself'
    for fragment in owned:
        documented_block(fragment)


# Every block no other test runs, in reading order (studies, the real-time run, ...): longer
# than the suite's per-test limit (pytest.ini).
@pytest.mark.timeout(2700)
def test_every_command_runs_as_written():
    owned = owned_fragments()
    for info, lines in README_BLOCKS:
        if info != 'sh' or any(f in line for f in owned for line in lines):
            continue
        run_block(lines)


#: The genuine C++ parts a full-ROS block's lines need (tests/genuine.py), by what they run.
GENUINE = (('hardware_interface:=ros2_control_topics', 'ros2_control_topics'),
           ('controller_manager', 'ros2_control'), ('ros2 control ', 'ros2_control'),
           ('ros2 bag ', 'rosbag2'))


def _genuine_setup(lines) -> str:
    """The set-up lines of the genuine parts the block needs (installed from ../shared where
    they are missing; a part that cannot be had is left out, and the block then reports what
    it needs)."""
    from genuine import available
    parts = sorted({part for line in lines for what, part in GENUINE if what in line})
    return ''.join(f' && {line}' for line in (available(p) for p in parts) if line)


def _unavailable(line: str, setup: str) -> str:
    """What ``line`` needs that this machine does not have ('' if nothing): the project's own
    packages come from the first block's colcon build; other packages, ``ros2 bag`` and rviz2
    are looked up as a user's shell would find them (with the genuine parts' set-up)."""
    words = line.split()
    if words[0] == 'rviz2':
        return '' if shutil.which('rviz2') else 'rviz2'
    if words[:2] == ['ros2', 'control']:
        p = subprocess.run(['bash', '-c', f'{setup} && ros2 pkg prefix ros2controlcli'],
                           cwd=ROOT, capture_output=True, text=True, timeout=120)
        return '' if p.returncode == 0 else 'ros2 control (ros2controlcli)'
    if words[:2] == ['ros2', 'bag']:
        p = subprocess.run(['bash', '-c', f'{setup} && ros2 bag --help'], cwd=ROOT,
                           capture_output=True, text=True, timeout=120)
        return '' if p.returncode == 0 else 'ros2 bag (rosbag2)'
    if words[:2] in (['ros2', 'run'], ['ros2', 'launch']) and \
            not words[2].startswith('cop_balance'):
        p = subprocess.run(['bash', '-c', f'{setup} && ros2 pkg prefix {words[2]}'], cwd=ROOT,
                           capture_output=True, text=True, timeout=120)
        return '' if p.returncode == 0 else f'the package {words[2]}'
    return ''


def _interrupted_code(line: str) -> int:
    """The exit code a background line may end with on Ctrl-C besides 0: a ros2cli verb that
    runs in the ``ros2`` process itself (``ros2 topic pub``, ``ros2 bag record``, ...) returns
    signal.SIGINT, 2, on KeyboardInterrupt (ros2cli/cli.py: ``rc = signal.SIGINT``); ``ros2
    run`` and ``ros2 launch`` return their processes' own codes, which must be 0."""
    words = line.split()
    return 2 if words[0] == 'ros2' and words[1] not in ('run', 'launch') else 0


@pytest.mark.timeout(1500)
def test_full_ros_blocks_run_with_the_genuine_tools():
    from ros2_cli import ensure_ros2, VENV_BIN
    ensure_ros2()
    setup = f'. {VENV_BIN}/activate'
    ran, skipped = [], []
    try:
        for info, lines in README_BLOCKS:
            if info != 'sh full-ros':
                continue
            if ran:                # the first block built and sourced the workspace
                setup_ws = f'{setup} && . install/setup.sh'
            else:
                assert lines[0].startswith('colcon build'), lines
                setup_ws = setup
            setup_ws += _genuine_setup(lines)
            missing = sorted({m for m in (_unavailable(line, setup_ws) for line in lines) if m})
            if missing:
                skipped.append(f'{lines[0]} ... (needs {", ".join(missing)})')
                continue
            script = ['set -em', setup_ws, 'pids=()', 'oks=()']
            for line in lines:
                script += [line, 'pids+=($!)', f'oks+=({_interrupted_code(line)})'] \
                    if line.endswith('&') else [line]
            # Ctrl-C to each background job's process group (what a terminal's Ctrl-C reaches:
            # `ros2 run` waits for its node to end on it); each must end with exit code 0, or
            # the code the genuine tool gives an interrupt by design.
            script.append('for i in "${!pids[@]}"; do kill -INT -- "-${pids[$i]}"; rc=0; '
                          'wait "${pids[$i]}" || rc=$?; if [ "$rc" != 0 ] && '
                          '[ "$rc" != "${oks[$i]}" ]; then echo "background job $i exited '
                          '$rc"; exit 1; fi; done')
            proc = subprocess.Popen(['bash', '-c', '\n'.join(script)], cwd=ROOT, text=True,
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                    start_new_session=True)
            try:
                out, _ = proc.communicate(timeout=600)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                out, _ = proc.communicate()
                pytest.fail(f'full-ros block timed out: {lines}\n{out[-4000:]}')
            assert proc.returncode == 0, f'{lines}\nexit {proc.returncode}\n{out[-4000:]}'
            for bad in ('Traceback', 'command not found', 'No such file or directory'):
                assert bad not in out, f'{lines}\n{out[-4000:]}'
            ran.append(lines[0])
    finally:
        subprocess.run(['bash', '-c', f'{setup} && ros2 daemon stop'], cwd=ROOT,
                       capture_output=True, timeout=60)
    for block in skipped:
        warnings.warn(f'full-ros block NOT run here: {block}')
    # The blocks this machine can run: the colcon build and launch, the hardware-path
    # controller, the parameter tools.
    assert len(ran) >= 3, (ran, skipped)
