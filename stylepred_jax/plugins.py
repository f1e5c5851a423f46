"""User modules named by `config.imports`, imported before any registry is read (docs/extending.md).

A module that registers a model (`@register_model`), a dataset or a protocol
becomes usable from the command line with
`--config.imports="('my_baseline',)" --config.model.name=damped`. The current
directory is put on `sys.path` first, so a module beside the command is found.
"""
from __future__ import annotations

import importlib
import os
import sys

from stylepred_jax.errors import ConfigError

_DONE: set[str] = set()


def load_imports(config) -> None:
  names = tuple(config.get("imports", ()) or ())
  if isinstance(config.get("imports", ()), str):
    raise ConfigError(f"config.imports={config.imports!r}: expected a tuple of module names, "
                      f"e.g. --config.imports=\"('my_baseline',)\"")
  if names and os.getcwd() not in sys.path:
    sys.path.insert(0, os.getcwd())
  for name in names:
    if name in _DONE:
      continue
    try:
      importlib.import_module(name)
    except ImportError as e:
      raise ConfigError(f"config.imports: cannot import {name!r} ({e}); it must be a module on "
                        f"the Python path or in the current directory ({os.getcwd()})") from None
    _DONE.add(name)
