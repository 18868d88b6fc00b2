"""Exception types shared by every quav-ftc package."""


class QuavError(Exception):
    """Base class of every error quav-ftc raises on purpose."""


class ConfigError(QuavError, ValueError):
    """A scenario value is missing, malformed or physically meaningless.

    The message names the field (dotted path), the value and what was expected.
    """

    def __init__(self, field: str, value: object, expected: str):
        self.field = field
        self.value = value
        self.expected = expected
        super().__init__(f'{field}: got {value!r}, expected {expected}')

    def __reduce__(self):
        # Pickled with its fields (a worker process's error reaches the caller whole).
        return type(self), (self.field, self.value, self.expected)


class DivergenceError(QuavError, RuntimeError):
    """The closed loop left the region where the model and the controller are meaningful."""

    def __init__(self, agent: str, t_s: float, what: str):
        self.agent = agent
        self.t_s = t_s
        self.what = what
        super().__init__(f'{agent} diverged at t = {t_s:.3f} s: {what}')

    def __reduce__(self):
        return type(self), (self.agent, self.t_s, self.what)
