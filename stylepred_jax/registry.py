"""One registry pattern for models, datasets and protocols (docs/extending.md).

A `Registry` maps a config value (`config.model.name`, `config.data.name`,
`config.eval.protocol`) to what it names. Each package's `__init__` imports
its built-in members after creating the registry, so no module imports back
into its own package's registry at load time through a circle.
"""
from __future__ import annotations

from typing import Any, Callable, Generic, TypeVar

from stylepred_jax.errors import ConfigError

T = TypeVar("T")


class Registry(Generic[T]):
  """`name -> entry`, with a lookup error naming the config key and the known names."""

  def __init__(self, kind: str, config_key: str, hint: str = ""):
    self.kind, self.config_key, self.hint = kind, config_key, hint
    self._entries: dict[str, T] = {}

  def add(self, name: str, entry: T, same: Callable[[T, T], bool] = lambda a, b: a is b) -> T:
    """Register `entry`; a second, different entry under the same name is an error."""
    if name in self._entries and not same(self._entries[name], entry):
      raise ValueError(f"{self.kind} {name!r} is registered twice")
    self._entries[name] = entry
    return entry

  def decorator(self, name: str, wrap: Callable[[Callable], T] | None = None):
    """`@registry.decorator(name)`: registers the decorated function (or `wrap(fn)`)."""
    def deco(fn):
      self.add(name, wrap(fn) if wrap else fn,
               (lambda a, b: getattr(a, "builder", a) is getattr(b, "builder", b)))
      return fn
    return deco

  def names(self) -> tuple[str, ...]:
    return tuple(sorted(self._entries))

  def get(self, name: str) -> T:
    if name not in self._entries:
      raise ConfigError(f"config.{self.config_key}={name!r}: unknown {self.kind}; expected one of "
                        f"{sorted(self._entries)}" + (f". {self.hint}" if self.hint else ""))
    return self._entries[name]

  def __contains__(self, name: Any) -> bool:
    return name in self._entries
