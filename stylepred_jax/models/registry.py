"""Model registry: `config.model.name` -> a builder (docs/extending.md).

A builder is `fn(model_config, layout) -> flax.linen.Module`. Built-in
builders are `from_block(Module, block, ...)`: the module's fields are the
keys of its config block, so nothing is passed by hand and every default is
the config's (`configs/base.py`). `trainable=False` marks parameter-free
baselines; `loss` is the loss the model trains with when
`config.train.loss = "auto"`.
"""
from __future__ import annotations

import dataclasses
from typing import Callable

import flax.linen as nn

from stylepred_jax.errors import ConfigError
from stylepred_jax.layout import FrameLayout
from stylepred_jax.registry import Registry


@dataclasses.dataclass(frozen=True)
class ModelSpec:
  name: str
  builder: Callable[..., nn.Module]
  trainable: bool
  loss: str


MODELS: Registry[ModelSpec] = Registry(
    "model", "model.name", "To add one, register it with @register_model in a module and pass "
    "--config.imports=\"('your_module',)\" (docs/extending.md)")


def register_model(name: str, trainable: bool = True, loss: str = "paper"):
  """Decorator registering `builder(model_config, layout) -> nn.Module` under `name`."""
  return MODELS.decorator(name, lambda fn: ModelSpec(name, fn, trainable, loss))


def known_models() -> tuple[str, ...]:
  return MODELS.names()


def model_spec(name: str) -> ModelSpec:
  return MODELS.get(name)


def build_model(cfg, layout: FrameLayout) -> nn.Module:
  """`config.model` + the dataset's (reduced) layout -> a Flax module."""
  return model_spec(cfg.name).builder(cfg, layout)


def is_trainable(cfg) -> bool:
  return model_spec(cfg.name).trainable


def module_fields(cls) -> tuple[str, ...]:
  """The constructor fields of a Linen module class (without Flax's `parent` / `name`)."""
  return tuple(f.name for f in dataclasses.fields(cls) if f.init and f.name not in ("parent", "name"))


def from_block(cls, block, where: str, **fixed):
  """`cls(**fixed, **{field: block[field]})` for every other field of `cls` that `block` has.

  `where` names the block in errors ("model", "model.tprnn"). Lists become
  tuples (Linen fields must hash). A field the block lacks keeps the module's
  default, which is itself read from `configs/base.py`.
  """
  kwargs = dict(fixed)
  for f in module_fields(cls):
    if f in fixed or f not in block:
      continue
    v = block[f]
    kwargs[f] = tuple(v) if isinstance(v, list) else v
  try:
    return cls(**kwargs)
  except TypeError as e:
    raise ConfigError(f"config.{where}: cannot build {cls.__name__}: {e}") from None


def choice(cfg, key: str, allowed) -> str:
  """`cfg[key]` checked against `allowed`, with an error naming `config.model.<key>`."""
  v = cfg[key]
  if v not in allowed:
    raise ValueError(f"config.model.{key}={v!r}; expected one of {list(allowed)}")
  return v


def example_input(model: nn.Module, layout: FrameLayout):
  """Zeros shaped like one input window: (1, N, D) frames, or (1, N, dim) joint positions."""
  import jax.numpy as jnp
  dim = int(model.dim) if getattr(model, "space", "frames") == "xyz" else layout.dim
  return jnp.zeros((1, model.num_cond, dim), jnp.float32)


def init_params(model: nn.Module, rng, example_frames):
  """The model's freshly initialised params for input like `example_frames` (1, N, D)."""
  return model.init({"params": rng, "latent": rng}, example_frames, train=False)["params"]


def param_shapes(model: nn.Module, example_frames):
  """The params' shapes and dtypes (`jax.ShapeDtypeStruct`s), computed without initialising."""
  import jax
  return jax.eval_shape(lambda: init_params(model, jax.random.PRNGKey(0), example_frames))
