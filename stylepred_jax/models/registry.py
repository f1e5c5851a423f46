"""Model registry: `config.model.name` -> a builder (docs/extending.md).

A builder is `fn(model_config, layout) -> flax.linen.Module`; it reads its own
config block. `trainable=False` marks parameter-free baselines; `loss` is the
loss the model trains with when `config.train.loss = "auto"`.
"""
from __future__ import annotations

import dataclasses
from typing import Callable

import flax.linen as nn

from stylepred_jax.errors import ConfigError
from stylepred_jax.layout import FrameLayout


@dataclasses.dataclass(frozen=True)
class ModelSpec:
  name: str
  builder: Callable[..., nn.Module]
  trainable: bool
  loss: str


_MODELS: dict[str, ModelSpec] = {}


def register_model(name: str, trainable: bool = True, loss: str = "paper"):
  """Decorator registering `builder(model_config, layout) -> nn.Module` under `name`."""
  def deco(builder):
    if name in _MODELS and _MODELS[name].builder is not builder:
      raise ValueError(f"model {name!r} is registered twice")
    _MODELS[name] = ModelSpec(name, builder, trainable, loss)
    return builder
  return deco


def known_models() -> tuple[str, ...]:
  return tuple(sorted(_MODELS))


def model_spec(name: str) -> ModelSpec:
  if name not in _MODELS:
    raise ConfigError(f"config.model.name={name!r}: unknown model; expected one of {sorted(_MODELS)}. "
                     f"To add one, register it with @register_model in a module and pass "
                     f"--config.imports=\"('your_module',)\" (docs/extending.md)")
  return _MODELS[name]


def build_model(cfg, layout: FrameLayout) -> nn.Module:
  """`config.model` + the dataset's (reduced) layout -> a Flax module."""
  return model_spec(cfg.name).builder(cfg, layout)


def is_trainable(cfg) -> bool:
  return model_spec(cfg.name).trainable


def choice(cfg, key: str, allowed) -> str:
  """`cfg[key]` checked against `allowed`, with an error naming `config.model.<key>`."""
  v = cfg[key]
  if v not in allowed:
    raise ValueError(f"config.model.{key}={v!r}; expected one of {list(allowed)}")
  return v
