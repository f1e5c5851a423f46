"""Dataset registry: `config.data.name` -> a builder `fn(config.data) -> MotionDataset`.

A new dataset is one module with a `@register("name")` builder, plus one line
in `_load_builtin` (docs/extending.md).
"""
from __future__ import annotations

from typing import Callable

from stylepred_jax.data.pipeline import MotionDataset

_BUILDERS: dict[str, Callable] = {}


def register(name: str):
  def deco(fn):
    _BUILDERS[name] = fn
    return fn
  return deco


def _load_builtin():
  from stylepred_jax.data import h36m, stylized, synthetic  # noqa: F401


def known_datasets() -> tuple[str, ...]:
  _load_builtin()
  return tuple(sorted(_BUILDERS))


def build_dataset(data_config) -> MotionDataset:
  """`config.data` -> MotionDataset; unknown `config.data.name` is an error."""
  _load_builtin()
  name = data_config.name
  if name not in _BUILDERS:
    raise ValueError(f"config.data.name={name!r} is not a known dataset; "
                     f"expected one of {sorted(_BUILDERS)}")
  return _BUILDERS[name](data_config)
