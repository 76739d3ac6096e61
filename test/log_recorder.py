"""A logger stand-in for tests: ``info`` / ``warning`` / ``error`` lines recorded (stdlib only)."""


class LogRecorder:
    """Record ``('I' | 'W' | 'E', message)`` in :attr:`lines`, in order."""

    def __init__(self):
        self.lines = []

    def info(self, message):
        self.lines.append(('I', message))

    def warning(self, message):
        self.lines.append(('W', message))

    def error(self, message):
        self.lines.append(('E', message))
