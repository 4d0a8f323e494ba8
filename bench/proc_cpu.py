"""CPU time of a process's children from /proc, for the benches that share out the cores."""

import os
from pathlib import Path
from typing import List, Tuple

TICK = os.sysconf('SC_CLK_TCK')


def children_cpu(parent: int) -> List[Tuple[List[bytes], float]]:
    """(command line, user + system CPU time [s]) of each living child of ``parent``."""
    out = []
    for pid in filter(str.isdigit, os.listdir('/proc')):
        try:
            stat = Path(f'/proc/{pid}/stat').read_text()
            args = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        fields = stat[stat.rindex(')') + 2:].split()
        if int(fields[1]) == parent:
            out.append((args, (int(fields[11]) + int(fields[12])) / TICK))
    return out
