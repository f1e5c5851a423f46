"""Every file the project writes goes through here: atomic, and JSON is strict.

A write goes to a temporary file in the destination's directory, is fsynced,
and replaces the destination with `os.replace`, so a reader (or a crash, a
full disk, a kill) sees the old file or the new one, never a torn one.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import tempfile
from typing import Any

import numpy as np


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> str:
  path = os.fspath(path)
  d = os.path.dirname(os.path.abspath(path))
  os.makedirs(d, exist_ok=True)
  fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=d)
  try:
    os.fchmod(fd, _FILE_MODE)
    with os.fdopen(fd, "wb") as f:
      f.write(data)
      f.flush()
      os.fsync(f.fileno())
    os.replace(tmp, path)
  except BaseException:
    if os.path.exists(tmp):
      os.unlink(tmp)
    raise
  return path


def _umask() -> int:
  m = os.umask(0)
  os.umask(m)
  return m


_FILE_MODE = 0o666 & ~_umask()     # what open(path, "w") would give (mkstemp gives 0600)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike):
  """For writers that want a file name (e.g. matplotlib's GIF writer): yields a temporary
  path in the destination's directory, then fsyncs it and moves it over `path`."""
  path = os.fspath(path)
  d = os.path.dirname(os.path.abspath(path))
  os.makedirs(d, exist_ok=True)
  base, ext = os.path.splitext(os.path.basename(path))
  fd, tmp = tempfile.mkstemp(prefix="." + base + ".", suffix=".tmp" + ext, dir=d)
  os.close(fd)
  try:
    yield tmp
    os.chmod(tmp, _FILE_MODE)
    with open(tmp, "rb+") as f:
      os.fsync(f.fileno())
    os.replace(tmp, path)
  finally:
    if os.path.exists(tmp):
      os.unlink(tmp)


def atomic_savefig(fig, path: str | os.PathLike, **kwargs) -> str:
  """`fig.savefig` through an in-memory buffer and `atomic_write_bytes`."""
  buf = io.BytesIO()
  fmt = os.path.splitext(os.fspath(path))[1].lstrip(".") or "png"
  fig.savefig(buf, format=fmt, **kwargs)
  return atomic_write_bytes(path, buf.getvalue())


def atomic_write_text(path: str | os.PathLike, text: str) -> str:
  return atomic_write_bytes(path, text.encode("utf-8"))


def to_strict_json(obj: Any) -> tuple[Any, bool]:
  """(copy of `obj` with numpy types made native and non-finite floats -> None, any_nonfinite)."""
  bad = False

  def conv(x):
    nonlocal bad
    if isinstance(x, dict):
      return {str(k): conv(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
      return [conv(v) for v in x]
    if isinstance(x, np.ndarray):
      return conv(x.tolist())
    if isinstance(x, (np.integer,)):
      return int(x)
    if isinstance(x, (float, np.floating)):
      if not math.isfinite(float(x)):
        bad = True
        return None
      return float(x)
    return x
  return conv(obj), bad


def atomic_write_json(path: str | os.PathLike, obj: Any, indent: int | None = 1) -> str:
  """Strict JSON (no NaN/Infinity tokens): non-finite numbers become null, and a
  top-level dict gets `"nonfinite_values": true` when any was replaced."""
  clean, bad = to_strict_json(obj)
  if bad and isinstance(clean, dict):
    clean["nonfinite_values"] = True
  return atomic_write_text(path, json.dumps(clean, indent=indent, allow_nan=False) + "\n")


def atomic_savez(path: str | os.PathLike, **arrays: np.ndarray) -> str:
  """`np.savez` to memory, then an atomic write (load with allow_pickle=False)."""
  buf = io.BytesIO()
  np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})
  return atomic_write_bytes(path, buf.getvalue())


def read_json(path: str | os.PathLike) -> Any:
  with open(path, encoding="utf-8") as f:
    return json.load(f)
