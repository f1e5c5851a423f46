"""Protocol registry: `config.eval.protocol` -> `fn(dataset, config, split) -> list[WindowSet]`."""
from __future__ import annotations

from typing import Callable

from stylepred_jax.errors import ConfigError

_PROTOCOLS: dict[str, Callable] = {}


def register_protocol(name: str):
  """Decorator: `fn(dataset, config, split) -> list[WindowSet]` under `name`."""
  def deco(fn):
    _PROTOCOLS[name] = fn
    return fn
  return deco


def known_protocols() -> tuple[str, ...]:
  return tuple(sorted(_PROTOCOLS))


def get_protocol(name: str) -> Callable:
  if name not in _PROTOCOLS:
    raise ConfigError(f"config.eval.protocol={name!r}: unknown protocol; expected one of "
                      f"{sorted(_PROTOCOLS)}")
  return _PROTOCOLS[name]
