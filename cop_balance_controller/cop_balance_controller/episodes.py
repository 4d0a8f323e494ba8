"""Conditions and their episodes for the controller's /diagnostics and log (no ROS messages
here: the node builds the DiagnosticStatus)."""

LEVEL_NAMES = {0: 'OK', 1: 'WARN', 2: 'ERROR'}


class Episodes:
    """Conditions that start and end: logged once at each edge, reported with a level.

    A condition starts at once and ends only after ``hold`` s (node time) without it, so a
    condition that flickers from sample to sample is one episode, one log line.
    """

    def __init__(self, logger) -> None:
        self.logger = logger
        self.active = {}        # key -> (level, text)
        self.last_seen = {}     # key -> time [s]
        self.count = {}         # key -> number of episodes
        self.changed = False

    def update(self, key: str, present: bool, now: float, hold: float, level: int = 1,
               text: str = '') -> None:
        if present:
            self.last_seen[key] = now
            if key not in self.active:
                self.active[key] = (level, text)
                self.count[key] = self.count.get(key, 0) + 1
                # Two call sites: rclpy refuses one call site logging at two severities.
                if level >= 2:
                    self.logger.error(text)
                else:
                    self.logger.warning(text)
                self.changed = True
        elif key in self.active and now - self.last_seen.get(key, now) >= hold:
            del self.active[key]
            self.logger.info(f'recovered: {key}')
            self.changed = True

    def end(self, key: str) -> None:
        """End a condition at once (its cause is known to be gone)."""
        if key in self.active:
            del self.active[key]
            self.logger.info(f'recovered: {key}')
            self.changed = True

    def level(self) -> int:
        return max((lv for lv, _ in self.active.values()), default=0)
