"""The manual: the README and the ``docs/`` pages its "Where to read on" table links, in that
order (the order the doc test runs their commands in), and what tests read from them."""

from pathlib import Path
import re
from typing import Dict, List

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


def doc_table(header_start: str) -> List[Dict[str, str]]:
    """The rows (dicts of the header's cells) of the markdown table whose header row starts
    with ``header_start``, on whichever page holds it: what the manual claims, for a test to
    hold against what the commands print."""
    for page in doc_pages():
        lines = page.read_text().splitlines()
        for k, line in enumerate(lines):
            if line.startswith('| ' + header_start):
                head = [c.strip() for c in line.strip('|').split('|')]
                rows = []
                for row in lines[k + 2:]:
                    if not row.startswith('|'):
                        break
                    rows.append(dict(zip(head, (c.strip() for c in row.strip('|').split('|')))))
                return rows
    raise AssertionError(f'no page of the manual has a table starting "| {header_start}"')
