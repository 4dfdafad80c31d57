"""Reading one section of a YAML config: the typed getters both config readers
share (:mod:`funnelkit.config.build` for the build, :mod:`funnelkit.config.flight`
for ``forest:`` and ``flight:``).  Every problem is a ConfigError naming the
dotted key.
"""

from __future__ import annotations

import math

import numpy as np

from funnelkit.core.errors import ConfigError, shown


class Section:
    """One mapping of a YAML config at dotted ``path``: typed getters whose
    ConfigErrors name the key, and :meth:`finish`, which refuses keys nobody read."""


    def __init__(self, data, path: str):
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ConfigError(path or "<root>", f"expected a mapping, found {type(data).__name__}")
        self.data = data
        self.path = path
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def get(self, name, default=...):
        self.used.add(name)
        if name not in self.data:
            if default is ...:
                raise ConfigError(self.key(name), "is required")
            return default
        return self.data[name]

    def number(self, name, default=..., *, positive=False, nonnegative=False) -> float:
        value = self.get(name, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(self.key(name), f"expected a number, found {shown(value)}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(self.key(name), f"expected a finite number, found {value}")
        if positive and value <= 0:
            raise ConfigError(self.key(name), f"expected a positive number, found {value}")
        if nonnegative and value < 0:
            raise ConfigError(self.key(name), f"expected a non-negative number, found {value}")
        return value

    def integer(self, name, default=..., *, minimum=None, maximum=None) -> int:
        value = self.get(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(self.key(name), f"expected an integer, found {shown(value)}")
        if minimum is not None and value < minimum:
            raise ConfigError(self.key(name), f"expected an integer >= {minimum}, found {value}")
        if maximum is not None and value > maximum:
            raise ConfigError(self.key(name), f"expected an integer <= {maximum}, found {value}")
        return value

    def boolean(self, name, default=...) -> bool:
        value = self.get(name, default)
        if not isinstance(value, bool):
            raise ConfigError(self.key(name), f"expected true or false, found {shown(value)}")
        return value

    def choice(self, name, options, default=...) -> str:
        value = self.get(name, default)
        if not isinstance(value, str) or value not in options:
            raise ConfigError(
                self.key(name), f"expected one of {', '.join(options)}, found {shown(value)}"
            )
        return value

    def vector(self, name, length, default=...) -> tuple[float, ...]:
        value = self.get(name, default)
        if not isinstance(value, (list, tuple)) or len(value) != length:
            raise ConfigError(
                self.key(name), f"expected a list of {length} numbers, found {shown(value)}"
            )
        out = []
        for v in value:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(self.key(name), f"expected finite numbers, found {shown(v)}")
            out.append(float(v))
        return tuple(out)

    def matrix(self, name, size, default=..., *, positive_definite=True) -> np.ndarray:
        """A square matrix, given as its diagonal (list) or in full (list of lists)."""
        value = self.get(name, default)
        key = self.key(name)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and size == 1:
            value = [value]
        try:
            array = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(
                key, f"expected a list of numbers or a {size}x{size} matrix"
            ) from None
        if array.shape == (size,):
            array = np.diag(array)
        if array.shape != (size, size):
            raise ConfigError(
                key,
                f"expected {size} diagonal entries or a {size}x{size} matrix, "
                f"found shape {array.shape}",
            )
        if not np.all(np.isfinite(array)):
            raise ConfigError(key, "expected finite entries")
        if np.max(np.abs(array - array.T)) > 1e-12 * max(1.0, np.max(np.abs(array))):
            raise ConfigError(key, "expected a symmetric matrix")
        if positive_definite and np.linalg.eigvalsh(array).min() <= 0:
            raise ConfigError(key, "expected a positive definite matrix")
        return array

    def sub(self, name, default=...) -> Section:
        return Section(self.get(name, default), self.key(name))

    def finish(self):
        # Keys are compared as text: YAML keys may be numbers, null or booleans too.
        unknown = sorted((k for k in self.data if k not in self.used), key=repr)
        if unknown:
            raise ConfigError(self.key(shown(unknown[0]).strip("'")), "unknown key")
