"""Small helpers shared by the text-format readers (H3.6M, BVH).

Numbers are ASCII only: Python's `float` and `int` also accept fullwidth
digits, underscores and (via `str.isdigit`) superscripts, which a motion file
never contains on purpose.
"""
import re

import numpy as np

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


# The characters of a block `plain_table` may read: ASCII digits, sign, point, exponent,
# the separators and line ends. No letters, so no nan, inf or hexadecimal.
_PLAIN_CHARS = "0123456789+-.eE \t\r\n"


def plain_table(text: str, cols: int, delimiter: str | None) -> np.ndarray | None:
  """The fast path of a reader's numeric block: `text` as a (rows, cols) float64 array, or
  None where the reader's line-by-line path must run instead (and name the line at fault).

  An array only when every line that is not blank holds `cols` numbers of the grammar
  `is_number` accepts, `delimiter`-separated (None: whitespace), each finite and below
  MAX_ABS_VALUE: the characters are checked first, so numpy's C reader sees only plain
  decimals, which it and Python's `float` both round correctly. The same array as the
  line-by-line parse (tests/test_h36m.py); 3x faster on the H3.6M files
  (docs/performance.md, "Evaluation").
  """
  allowed = _PLAIN_CHARS + (delimiter or "")
  if text.translate(str.maketrans("", "", allowed)):
    return None
  lines = [line for line in text.splitlines() if line.strip()]
  if not lines:
    return None
  try:
    table = np.loadtxt(lines, delimiter=delimiter, dtype=np.float64, comments=None, ndmin=2)
  except ValueError:
    return None
  if table.shape != (len(lines), cols) or not (np.abs(table) < MAX_ABS_VALUE).all():
    return None
  return table
