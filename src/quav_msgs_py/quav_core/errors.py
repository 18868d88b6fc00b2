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

    def prefixed(self, prefix: str) -> 'ConfigError':
        """The same error, its field named within ``prefix`` ('run 3: faults.0.time_s')."""
        return ConfigError(f'{prefix}{self.field}', self.value, self.expected)


class UnknownKeyError(ConfigError):
    """A mapping holds a key its schema does not know: the message blames the key, not its
    value, and lists the keys that are known there."""

    def __init__(self, field: str, key: object, known):
        self.key = key
        self.known = tuple(known)
        where = f'{field}.{key}' if field and not field.endswith(' ') else f'{field}{key}'
        QuavError.__init__(self, f'{where}: unknown key {str(key)!r}; known keys here: '
                           + ', '.join(self.known))
        self.field, self.value, self.expected = where, key, 'one of ' + ', '.join(self.known)
        self._parent = field

    def __reduce__(self):
        return type(self), (self._parent, self.key, self.known)

    def prefixed(self, prefix: str) -> 'ConfigError':
        parent = f'{prefix}{self._parent}'
        return UnknownKeyError(parent if self._parent else f'{prefix}', self.key, self.known)


class DivergenceError(QuavError, RuntimeError):
    """The closed loop left the region where the model and the controller are meaningful."""

    def __init__(self, agent: str, t_s: float, what: str):
        self.agent = agent
        self.t_s = t_s
        self.what = what
        super().__init__(f'{agent} diverged at t = {t_s:.3f} s: {what}')

    def __reduce__(self):
        return type(self), (self.agent, self.t_s, self.what)
