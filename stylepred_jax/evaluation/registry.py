"""Protocol registry: `config.eval.protocol` -> `fn(dataset, config, split) -> list[WindowSet]`."""
from __future__ import annotations

from typing import Callable

from stylepred_jax.registry import Registry

PROTOCOLS: Registry = Registry("protocol", "eval.protocol")


def register_protocol(name: str):
  """Decorator: `fn(dataset, config, split) -> list[WindowSet]` under `name`."""
  return PROTOCOLS.decorator(name)


def known_protocols() -> tuple[str, ...]:
  return PROTOCOLS.names()


def get_protocol(name: str) -> Callable:
  return PROTOCOLS.get(name)
