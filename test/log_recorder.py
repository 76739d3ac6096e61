"""A logger stand-in for tests: ``warning`` / ``error`` lines recorded (stdlib only)."""


class LogRecorder:
    """Record ``('W', message)`` and ``('E', message)`` in :attr:`lines`, in order."""

    def __init__(self):
        self.lines = []

    def warning(self, message):
        self.lines.append(('W', message))

    def error(self, message):
        self.lines.append(('E', message))
