"""Mutations of real motion files for the reader fuzz suite and `benchmarks/fuzz_readers.py`.

`mutate(data, rng)` returns (kind, mutated bytes); `outcome(path, reader)`
classifies what the reader did with a file: "parsed, finite", "project error
with file", or a failure ("other exception: ...", "wrong shape", "non-finite").
"""
from __future__ import annotations

import re

import numpy as np

NUM = re.compile(rb"-?\d+\.\d+(?:[eE][+-]?\d+)?")


def _numbers(data: bytes):
  return [m.span() for m in NUM.finditer(data)]


def _replace_span(data, span, new: bytes):
  return data[:span[0]] + new + data[span[1]:]


def mutate(data: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
  """One random mutation that applies to `data` (kinds that do not apply are redrawn)."""
  for _ in range(50):
    kind, out = _mutate_once(data, rng)
    if kind != "identity":
      return kind, out
  return kind, out


def _mutate_once(data: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
  kinds = ["truncate", "garbage_token", "huge_number", "utf16", "stray_byte", "drop_brace",
           "extra_brace", "count", "superscript", "delete_line", "duplicate_line", "deep_nesting",
           "nan_token", "empty", "swap_comma"]
  kind = kinds[int(rng.integers(len(kinds)))]
  nums = _numbers(data)
  if kind == "truncate":
    return kind, data[:int(rng.integers(0, max(1, len(data))))]
  if kind == "garbage_token" and nums:
    tok = [b"abc", b"1.2.3", b"--", b"0x1f", b"1e", b"{", b"}", b"JOINT", b"\t", b",,"][int(rng.integers(10))]
    return kind, _replace_span(data, nums[int(rng.integers(len(nums)))], tok)
  if kind == "huge_number" and nums:
    tok = [b"1e308", b"3e38", b"-1e300", b"1e6", b"9999999", b"1e-320"][int(rng.integers(6))]
    return kind, _replace_span(data, nums[int(rng.integers(len(nums)))], tok)
  if kind == "utf16":
    return kind, data.decode("latin-1").encode("utf-16")
  if kind == "stray_byte":
    i = int(rng.integers(0, max(1, len(data))))
    return kind, data[:i] + bytes([int(rng.integers(0x80, 0x100))]) + data[i:]
  if kind in ("drop_brace", "extra_brace"):
    pos = [m.start() for m in re.finditer(rb"[{}]", data)]
    if pos:
      i = pos[int(rng.integers(len(pos)))]
      return kind, (data[:i] + data[i + 1:]) if kind == "drop_brace" else (data[:i] + b"}" + data[i:])
  if kind == "count":
    m = re.search(rb"(Frames:\s*)(\d+)|(CHANNELS\s+)(\d+)", data)
    if m:
      g = 2 if m.group(2) else 4
      new = str(max(0, int(m.group(g)) + int(rng.choice([-3, -1, 1, 5, 10**7])))).encode()
      return kind, data[:m.start(g)] + new + data[m.end(g):]
  if kind == "superscript":
    m = re.search(rb"Frames:\s*(\d+)", data)
    if m:
      return kind, data[:m.start(1)] + "\u00b2".encode() + data[m.end(1):]
    if nums:
      return kind, _replace_span(data, nums[0], "\u00b2".encode())
  lines = data.split(b"\n")
  if kind == "delete_line" and len(lines) > 1:
    i = int(rng.integers(len(lines)))
    return kind, b"\n".join(lines[:i] + lines[i + 1:])
  if kind == "duplicate_line" and len(lines) > 1:
    i = int(rng.integers(len(lines)))
    return kind, b"\n".join(lines[:i + 1] + lines[i:])
  if kind == "deep_nesting" and b"ROOT" in data:
    head, tail = data.split(b"MOTION", 1) if b"MOTION" in data else (data, b"")
    nest = b"".join(b"JOINT j%d\n{\nOFFSET 0 0 0\n" % i for i in range(3000))
    i = head.index(b"{") + 1
    return kind, head[:i] + b"\n" + nest + b"}\n" * 3000 + head[i:] + b"MOTION" + tail
  if kind == "nan_token" and nums:
    return kind, _replace_span(data, nums[int(rng.integers(len(nums)))], [b"nan", b"inf", b"-inf"][int(rng.integers(3))])
  if kind == "empty":
    return kind, b""
  if kind == "swap_comma" and b"," in data:
    i = data.index(b",")
    return kind, data[:i] + b";" + data[i + 1:]
  return "identity", data


def outcome(path: str, read, check) -> str:
  """Run `read(path)`; `check(result)` returns None when the result is finite and well shaped."""
  from stylepred_jax.errors import DataFileError
  try:
    problem = check(read(path), str(path))
  except DataFileError as e:
    return "project error with file" if str(path) in str(e) else f"project error WITHOUT file: {e}"
  except Exception as e:  # noqa: BLE001 - the point is to catch anything else
    return f"other exception: {type(e).__name__}: {str(e)[:120]}"
  return "parsed, finite" if problem is None else problem


def check_bvh(m, path: str) -> str | None:
  """The parsed motion, and its conversion to the paper's frames (as the dataset does it)."""
  from stylepred_jax.data import stylized
  if m.values.shape != (m.num_frames, sum(len(c) for c in m.channels)):
    return "wrong shape"
  if not np.isfinite(m.values).all():
    return "non-finite"
  frames, _ = stylized.to_frames(m, fps=25.0, where=path)
  if not np.isfinite(frames).all():
    return "non-finite frames"
  return None


def check_h36m(arr, path: str) -> str | None:
  if arr.ndim != 2 or arr.shape[1] != 99:
    return "wrong shape"
  return None if np.isfinite(arr).all() else "non-finite"
