"""Dataset registry: `config.data.name` -> a builder `fn(config.data) -> MotionDataset`.

A new dataset is one module with a `@register("name")` builder, plus one line
in `stylepred_jax/data/__init__.py` (docs/extending.md).
"""
from __future__ import annotations

from stylepred_jax.data.pipeline import MotionDataset
from stylepred_jax.registry import Registry

DATASETS: Registry = Registry("dataset", "data.name",
                              "To add one, register it with @register in a module (docs/extending.md)")


def register(name: str):
  """Decorator registering `builder(config.data) -> MotionDataset` under `name`."""
  return DATASETS.decorator(name)


def known_datasets() -> tuple[str, ...]:
  return DATASETS.names()


def build_dataset(data_config) -> MotionDataset:
  """`config.data` -> MotionDataset; unknown `config.data.name` is an error."""
  return DATASETS.get(data_config.name)(data_config)
