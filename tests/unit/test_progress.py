"""The progress bar of study, compare and replay-check (cop_balance_tools.runs.progress)."""

import io

from cop_balance_tools.runs.progress import Progress


class Tty(io.StringIO):
    def isatty(self):
        return True


def test_into_a_file_a_line_per_tenth_and_the_last():
    out = io.StringIO()
    bar = Progress(1000, 'samples', stream=out)
    for _ in range(1000):
        bar.update()
    lines = out.getvalue().splitlines()
    assert len(lines) == 10 and lines[-1].startswith('[' + '#' * 30 + '] 1000/1000 samples')
    assert '\r' not in out.getvalue()


def test_on_a_terminal_one_line_rewritten_and_text_printed_above_it(capsys):
    out = Tty()
    bar = Progress(3, 'runs', stream=out)
    bar.update({'error': None})
    bar.print('run 1 done')
    bar.update({'error': 'fell over'})
    bar.update({})
    text = out.getvalue()
    assert text.startswith('\r[') and text.endswith('3/3 runs, 1 errors, 0 s, eta 0 s\n')
    assert '\r\033[K' in text                           # cleared before the printed line
    assert capsys.readouterr().out == 'run 1 done\n'
