"""The manual: the README and the ``docs/`` pages its "Where to read on" table links, in that
order (the order the doc test runs their commands in), and what tests read from them."""

import os
from pathlib import Path
import re
import signal
import subprocess
import tempfile
from typing import Dict, List, Tuple

ROOT = Path(__file__).resolve().parents[1]


def doc_pages() -> List[Path]:
    """README.md first, then the ``docs/*.md`` pages in the order of its "Where to read on"
    table."""
    readme = ROOT / 'README.md'
    text = readme.read_text()
    start = text.index('## Where to read on')
    table = text[start:text.index('\n## ', start + 1)]
    pages = [readme]
    for name in re.findall(r'\]\((docs/[A-Za-z0-9_-]+\.md)\)', table):
        if ROOT / name not in pages:
            pages.append(ROOT / name)
    return pages


def doc_text() -> str:
    """Every page's text, whitespace collapsed (a claim may wrap anywhere)."""
    return ' '.join(' '.join(p.read_text().split()) for p in doc_pages())


def markdown_table(text: str, header_start: str) -> List[Dict[str, str]]:
    """The rows (dicts of the header's cells) of the markdown table in ``text`` whose header
    row starts with ``header_start`` (empty if there is none)."""
    lines = text.splitlines()
    for k, line in enumerate(lines):
        if line.startswith('| ' + header_start):
            head = [c.strip() for c in line.strip('|').split('|')]
            rows = []
            for row in lines[k + 2:]:
                if not row.startswith('|'):
                    break
                rows.append(dict(zip(head, (c.strip() for c in row.strip('|').split('|')))))
            return rows
    return []


def doc_table(header_start: str) -> List[Dict[str, str]]:
    """The rows of the markdown table whose header row starts with ``header_start``, on
    whichever page holds it: what the manual claims, for a test to hold against what the
    commands print."""
    for page in doc_pages():
        rows = markdown_table(page.read_text(), header_start)
        if rows:
            return rows
    raise AssertionError(f'no page of the manual has a table starting "| {header_start}"')


def blocks(text: str) -> List[Tuple[str, List[str]]]:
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


def all_blocks() -> List[Tuple[str, List[str]]]:
    """Every page's fenced blocks, in reading order."""
    return [block for page in doc_pages() for block in blocks(page.read_text())]


def documented_block(fragment: str) -> List[str]:
    """The command lines of the one ``sh`` block of the manual that has a line containing
    ``fragment``: what a test that owns that block runs (run_documented)."""
    found = [lines for info, lines in all_blocks()
             if info == 'sh' and any(fragment in line for line in lines)]
    assert len(found) == 1, f'{len(found)} sh blocks of the manual contain {fragment!r}'
    return found[0]


#: Where a test runs a block of the manual itself (and checks what it produced): the doc test
#: (test_readme.py) leaves those blocks to them instead of running the scenario twice.
OWNER_CALL = re.compile(r"run_documented\(\s*'([^']+)'")


def owned_fragments() -> Dict[str, Path]:
    """fragment -> the test module (or tests/conftest.py, for a fixture several modules
    share) that runs its block with run_documented."""
    owned = {}
    for path in [ROOT / 'tests' / 'conftest.py', *sorted((ROOT / 'tests').glob('*/test_*.py'))]:
        for fragment in OWNER_CALL.findall(path.read_text()):
            owned[fragment] = path
    return owned


def strip_comment(line: str) -> str:
    return re.sub(r'\s+#.*$', '', line)


def check_output(line: str, proc) -> None:
    """A documented command's run: exit 0, no traceback, nothing missing."""
    output = (proc.stdout or '') + (proc.stderr or '')
    shown = f'{(proc.stdout or "")[-3000:]}\n--- stderr:\n{(proc.stderr or "")[-3000:]}'
    assert proc.returncode == 0, f'{line}\nexit {proc.returncode}\n{shown}'
    for bad in ('Traceback', 'command not found', 'No such file or directory'):
        assert bad not in output, f'{line}\n{shown}'


def run_block(lines: List[str], timeout: float = 900.0) -> Dict[str, str]:
    """Run a ``sh`` block as the manual says: every line as written, in order, from the
    repository root, with bash; each must pass check_output. A line ending in ``&`` runs in the
    background for the lines after it and gets SIGINT at the end of the block (it must then
    exit 0). Returns each foreground line's stdout."""
    background, outputs = [], {}
    try:
        for line in lines:
            if line.startswith('#'):
                continue
            command = strip_comment(line)
            if command in ('make test', 'make test-fast'):
                # This suite is their run (the fast tier a part of it): what they would run.
                dry = subprocess.run(['make', '-n', command.split()[1]], cwd=ROOT,
                                     capture_output=True, text=True, timeout=60)
                check_output(line, dry)
                assert '-m pytest tests' in dry.stdout, dry.stdout
                if command == 'make test-fast':
                    assert '-m "not e2e or smoke"' in dry.stdout, dry.stdout
                continue
            if command.endswith('&'):
                log = tempfile.TemporaryFile('w+')
                background.append((line, log, subprocess.Popen(
                    ['bash', '-c', 'exec ' + command[:-1]], cwd=ROOT, text=True,
                    stdout=log, stderr=subprocess.STDOUT, start_new_session=True)))
                continue
            proc = _run_line(command, timeout)
            check_output(line, proc)
            outputs[line] = proc.stdout
            for bg_line, log, bg in background:
                assert bg.poll() is None, f'{bg_line} exited early:\n{_read(log)}'
    finally:
        _stop(background)
    return outputs


def _run_line(command: str, timeout: float) -> subprocess.CompletedProcess:
    """One foreground line in bash, in a process group of its own: whatever ends the test
    (its time limit, a failure) ends the line's processes with it - `cop-balance` starts node
    processes, which would go on in this ROS domain and cross the next test's."""
    proc = subprocess.Popen(['bash', '-c', command], cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    except BaseException:
        _end_group(proc)
        raise
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)


def _end_group(proc) -> None:
    """SIGINT to the process group (a terminal's Ctrl-C), SIGKILL after 30 s."""
    for sig, wait in ((signal.SIGINT, 30.0), (signal.SIGKILL, 10.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


def run_documented(fragment: str, timeout: float = 900.0) -> Dict[str, str]:
    """Run the manual's block that contains ``fragment`` (documented_block) as written; the
    caller checks what it produced. Returns each foreground line's stdout."""
    return run_block(documented_block(fragment), timeout)


def _read(log) -> str:
    log.seek(0)
    return log.read()


def _stop(background) -> None:
    """SIGINT to the block's background nodes, the last started first, each after the one
    before has exited (as one stops them in their terminals; nodes stopped at the same instant
    can meet Fast DDS's teardown livelock, docs/faults.md); each must exit 0."""
    failures = []
    for line, log, proc in reversed(background):
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            _end_group(proc)
        out = _read(log)
        log.close()
        if proc.returncode != 0 or 'Traceback' in out:
            failures.append(f'{line}: exit {proc.returncode}\n{out[-3000:]}')
    background.clear()
    assert not failures, '\n'.join(failures)
