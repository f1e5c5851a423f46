"""Dataset registry: `config.data.name` -> a builder `fn(config.data) -> MotionDataset`.

A new dataset is one module with a `@register("name")` builder, plus one line
in `stylepred_jax/data/__init__.py` (docs/extending.md).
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


def known_datasets() -> tuple[str, ...]:
  return tuple(sorted(_BUILDERS))


def build_dataset(data_config) -> MotionDataset:
  """`config.data` -> MotionDataset; unknown `config.data.name` is an error."""
  name = data_config.name
  if name not in _BUILDERS:
    raise ValueError(f"config.data.name={name!r} is not a known dataset; "
                     f"expected one of {sorted(_BUILDERS)}")
  return _BUILDERS[name](data_config)
