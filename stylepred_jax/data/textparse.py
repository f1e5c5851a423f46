"""Small helpers shared by the text-format readers (H3.6M, BVH).

Numbers are ASCII only: Python's `float` and `int` also accept fullwidth
digits, underscores and (via `str.isdigit`) superscripts, which a motion file
never contains on purpose.
"""
import re

_FLOAT = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:nan|inf|infinity)",
                    re.ASCII | re.IGNORECASE)
_INT = re.compile(r"\d+", re.ASCII)

# Sanity bound for angles (degrees or radians) and positions in a motion file.
MAX_ABS_VALUE = 1e6


def is_number(token: str) -> bool:
  """True when `token` is an ASCII decimal float (nan/inf included; callers reject them)."""
  return _FLOAT.fullmatch(token) is not None


def is_count(token: str) -> bool:
  """True when `token` is an ASCII non-negative integer."""
  return _INT.fullmatch(token) is not None


def parse_floats(tokens) -> list[float] | None:
  """[float(t) ...] when every token is an ASCII number, else None."""
  if not all(_FLOAT.fullmatch(t) for t in tokens):
    return None
  return [float(t) for t in tokens]
