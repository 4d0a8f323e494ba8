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
  its block, then gets SIGINT and must exit 0. A block that needs a tool that is not installed
  here (ros2_control's spawner, ``ros2 bag``, rviz2) is not run, and the test says so.
* anything else (output, usage synopses, YAML): not commands; no line in them may look like
  one of this checkout's commands (``.venv/bin/...``, ``make ...``), so none hides there.

``make test`` and ``make test-fast`` are the ``sh`` lines not run as such: this suite is their run
(the fast tier a part of it). They are checked with ``make -n`` (what they would run) instead.
"""

from pathlib import Path
import re
import os
import shutil
import signal
import subprocess
import tempfile
import warnings

import pytest

from doc_pages import doc_pages


ROOT = Path(__file__).resolve().parents[1]
FULL_ROS = ('colcon ', 'source ', 'ros2 ', 'rviz2 ', 'rm -rf out/')
LOCAL = re.compile(r'^(\.venv/bin/|make\b)')


def blocks(text: str):
    """(info string, [command lines]) of every fenced block; continuation lines joined."""
    out = []
    for info, body in re.findall(r'^```([^\n]*)\n(.*?)^```', text, flags=re.M | re.S):
        lines, current = [], ''
        for raw in body.splitlines():
            current += raw.rstrip()
            if current.endswith('\\'):
                current = current[:-1] + ' '
                continue
            if current.strip():
                lines.append(current.strip())
            current = ''
        out.append((info.strip(), lines))
    return out


PAGES = doc_pages()
README_BLOCKS = [block for page in PAGES for block in blocks(page.read_text())]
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


def _strip_comment(line: str) -> str:
    return re.sub(r'\s+#.*$', '', line)


def _check(line: str, proc) -> None:
    output = (proc.stdout or '') + (proc.stderr or '')
    assert proc.returncode == 0, f'{line}\nexit {proc.returncode}\n{output[-4000:]}'
    for bad in ('Traceback', 'command not found', 'No such file or directory'):
        assert bad not in output, f'{line}\n{output[-4000:]}'


# Every README command in sequence (compare, studies, section 5, ...): longer than the suite's
# per-test limit (pytest.ini).
@pytest.mark.timeout(2700)
def test_every_command_runs_as_written():
    background = []
    block = None
    try:
        for k, line in COMMANDS:
            if k != block:
                _stop(background)
                block = k
            command = _strip_comment(line)
            if command in ('make test', 'make test-fast'):
                dry = subprocess.run(['make', '-n', command.split()[1]], cwd=ROOT,
                                     capture_output=True, text=True, timeout=60)
                _check(line, dry)
                assert '-m pytest tests' in dry.stdout
                if command == 'make test-fast':
                    assert '-m "not e2e or smoke"' in dry.stdout
                continue
            if command.endswith('&'):
                log = tempfile.TemporaryFile('w+')
                background.append((line, log, subprocess.Popen(
                    ['bash', '-c', 'exec ' + command[:-1]], cwd=ROOT, text=True,
                    stdout=log, stderr=subprocess.STDOUT)))
                continue
            proc = subprocess.run(['bash', '-c', command], cwd=ROOT, capture_output=True,
                                  text=True, timeout=900)
            _check(line, proc)
            for bg_line, log, bg in background:
                assert bg.poll() is None, f'{bg_line} exited early:\n{_read(log)}'
    finally:
        _stop(background)
    _check_compare_table()


def _read(log) -> str:
    log.seek(0)
    return log.read()


def _stop(background) -> None:
    """SIGINT to the block's background nodes; each must exit 0."""
    for _, _, proc in background:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    failures = []
    for line, log, proc in background:
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        out = _read(log)
        log.close()
        if proc.returncode != 0 or 'Traceback' in out:
            failures.append(f'{line}: exit {proc.returncode}\n{out[-3000:]}')
    background.clear()
    if failures:
        pytest.fail('\n'.join(failures))


def _check_compare_table() -> None:
    """The README's comparison table against out/compare/comparison.json, which the README's
    own `cop-balance compare -o out/compare` wrote just before (lockstep and seeded: the same
    figures up to the trajectory's timing on a loaded machine, a few ms of settling, 0.1 mm
    where the error is large)."""
    import json
    from doc_pages import doc_table
    path = ROOT / 'out' / 'compare' / 'comparison.json'
    assert path.is_file(), 'the README no longer runs cop-balance compare -o out/compare'
    measured = {(r['law'], r['scenario']): r for r in json.loads(path.read_text())}
    table = doc_table('law | scenario')
    assert {(r['law'], r['scenario']) for r in table} == set(measured)
    for row in table:
        m = measured[(row['law'], row['scenario'])]
        for key in ('settle_s', 'settle_true_s'):
            assert float(row[key]) == pytest.approx(m[key], abs=0.03), (row, key)
        for key in ('steady_mm', 'steady_true_mm'):
            assert float(row[key]) == pytest.approx(m[key], abs=0.1, rel=0.05), (row, key)
        assert (row['fell'] == 'yes') == m['fell'], row


def _unavailable(line: str, setup: str) -> str:
    """What ``line`` needs that this machine does not have ('' if nothing): the project's own
    packages come from the first block's colcon build; other packages, ``ros2 bag`` and rviz2
    are looked up as a user's shell would find them."""
    words = line.split()
    if words[0] == 'rviz2':
        return '' if shutil.which('rviz2') else 'rviz2'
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


@pytest.mark.timeout(1200)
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
            missing = sorted({m for m in (_unavailable(line, setup_ws) for line in lines) if m})
            if missing:
                skipped.append(f'{lines[0]} ... (needs {", ".join(missing)})')
                continue
            script = ['set -em', setup_ws, 'pids=()']
            for line in lines:
                script += [line, 'pids+=($!)'] if line.endswith('&') else [line]
            # Ctrl-C to each background job's process group (what a terminal's Ctrl-C reaches:
            # `ros2 run` waits for its node to end on it); each must end with exit code 0.
            script.append('for p in "${pids[@]}"; do kill -INT -- "-$p"; wait "$p"; done')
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
