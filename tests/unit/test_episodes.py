"""cop_balance_controller.episodes: a condition starts at once, ends after ``hold`` without it,
and is logged once at each edge (the controller's /diagnostics and log)."""

from cop_balance_controller.episodes import Episodes, LEVEL_NAMES


class Log:
    def __init__(self):
        self.lines = []

    def error(self, text):
        self.lines.append(('ERROR', text))

    def warning(self, text):
        self.lines.append(('WARN', text))

    def info(self, text):
        self.lines.append(('INFO', text))


def test_a_flickering_condition_is_one_episode_and_one_line_each_way():
    log = Log()
    ep = Episodes(log)
    for k in range(100):              # present every other step of 1 ms, for 0.1 s
        ep.update('low_load', k % 2 == 0, k * 0.001, hold=0.5, level=1, text='low load')
    assert ep.count == {'low_load': 1} and 'low_load' in ep.active
    assert log.lines == [('WARN', 'low load')]
    ep.update('low_load', False, 0.098 + 0.499, hold=0.5)   # not yet 0.5 s without it
    assert 'low_load' in ep.active
    ep.update('low_load', False, 0.098 + 0.5, hold=0.5)
    assert 'low_load' not in ep.active and log.lines[-1] == ('INFO', 'recovered: low_load')
    ep.update('low_load', True, 1.0, hold=0.5, text='low load')
    assert ep.count == {'low_load': 2}


def test_level_is_the_worst_active_and_end_is_at_once():
    log = Log()
    ep = Episodes(log)
    assert ep.level() == 0 and LEVEL_NAMES[ep.level()] == 'OK'
    ep.update('desired_clamped', True, 0.0, 0.5, 1, 'clamped')
    ep.update('sensor_timeout', True, 0.0, 0.5, 2, 'SAFE MODE')
    assert ep.level() == 2 and log.lines == [('WARN', 'clamped'), ('ERROR', 'SAFE MODE')]
    ep.changed = False
    ep.end('sensor_timeout')
    assert ep.level() == 1 and ep.changed
    assert log.lines[-1] == ('INFO', 'recovered: sensor_timeout')
    ep.end('sensor_timeout')                  # not active: nothing said
    assert len(log.lines) == 3
