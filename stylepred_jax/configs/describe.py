"""`--print_config`: the resolved config, one key a line, with the comments of `base.py`."""
from __future__ import annotations

import inspect
import json
import re

from stylepred_jax.configs import base

_ALIASES = {"c": "", "d": "data.", "m": "model.", "t": "train.", "e": "eval."}
_LINE = re.compile(r"^\s*(c|d|m|t|e)\.([A-Za-z0-9_.]+)\s*=.*?#\s*(.*)$")


def comments() -> dict[str, str]:
  """{dotted key: comment} from the assignments in configs/base.py (its block functions)."""
  out = {}
  for line in inspect.getsource(base).splitlines():
    m = _LINE.match(line)
    if m:
      key = _ALIASES[m.group(1)] + m.group(2)
      out[key.removeprefix("c.")] = m.group(3).strip()
  return out


def annotated(config) -> str:
  from stylepred_jax.workdir import flatten
  notes = comments()
  flat = flatten(json.loads(config.to_json_best_effort()))
  width = max(len(k) for k in flat)
  lines = []
  for k, v in flat.items():
    note = notes.get(k)
    lines.append(f"{k.ljust(width)} = {json.dumps(v)}" + (f"   # {note}" if note else ""))
  return "\n".join(lines)
