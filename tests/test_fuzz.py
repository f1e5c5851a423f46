"""Mutated real BVH and H3.6M files: each parses to finite values of the right shape or
raises the project's error naming the file; nothing else, and no hang."""
import pathlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from mutants import check_bvh, check_h36m, mutate, outcome
from stylepred_jax.data import bvh, h36m

SETTINGS = settings(max_examples=40, deadline=5000, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@pytest.fixture(scope="module")
def bvh_bytes(stylized_root):
  path = sorted((stylized_root / "bandai1-walk").rglob("*.bvh"))[0]
  lines = path.read_bytes().split(b"\n")
  head = lines.index(next(l for l in lines if l.startswith(b"Frame Time")))
  body = lines[head + 1:head + 31]                       # 30 frames keep each example fast
  lines = [l if not l.startswith(b"Frames:") else b"Frames: %d" % len(body) for l in lines[:head + 1]]
  return b"\n".join(lines + body) + b"\n"


@pytest.fixture(scope="module")
def h36m_bytes(h36m_root):
  return b"\n".join((h36m_root / "S1" / "walking_1.txt").read_bytes().split(b"\n")[:40]) + b"\n"


def test_the_unmutated_files_parse(bvh_bytes, h36m_bytes, tmp_path):
  (tmp_path / "a.bvh").write_bytes(bvh_bytes)
  (tmp_path / "a.txt").write_bytes(h36m_bytes)
  assert outcome(str(tmp_path / "a.bvh"), bvh.read, check_bvh) == "parsed, finite"
  assert outcome(str(tmp_path / "a.txt"), h36m.parse_text, check_h36m) == "parsed, finite"


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1))
def test_mutated_bvh(bvh_bytes, tmp_path, seed):
  kind, data = mutate(bvh_bytes, np.random.default_rng(seed))
  p = tmp_path / f"m{seed}.bvh"
  p.write_bytes(data)
  res = outcome(str(p), bvh.read, check_bvh)
  assert res in ("parsed, finite", "project error with file"), (kind, res)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1))
def test_mutated_h36m(h36m_bytes, tmp_path, seed):
  kind, data = mutate(h36m_bytes, np.random.default_rng(seed))
  p = tmp_path / f"m{seed}.txt"
  p.write_bytes(data)
  res = outcome(str(p), h36m.parse_text, check_h36m)
  assert res in ("parsed, finite", "project error with file"), (kind, res)


@pytest.mark.parametrize("pattern,repl,want", [
    (rb"Frames:\s+\d+", b"Frames: \xc2\xb2", "Frames: <count>"),
    (rb"Frame Time:\s+[0-9.]+", b"Frame Time: 100", "Frame Time must be in"),
    (rb"Frame Time:\s+[0-9.]+", b"Frame Time: 1e6", "in Frame Time is beyond"),
    (rb"OFFSET\s+[-0-9.]+", b"OFFSET 1e308", "sanity bound"),
])
def test_named_cases(bvh_bytes, tmp_path, pattern, repl, want):
  import re
  data = re.sub(pattern, repl, bvh_bytes, count=1)
  assert data != bvh_bytes
  p = tmp_path / "case.bvh"
  p.write_bytes(data)
  with pytest.raises(bvh.BVHError, match=want) as e:
    bvh.read(p)
  assert str(p) in str(e.value)


def test_corrupt_cache_entry_is_reparsed(h36m_bytes, tmp_path):
  src = tmp_path / "S1" / "walking_1.txt"
  src.parent.mkdir()
  src.write_bytes(h36m_bytes)
  cache = tmp_path / "cache"
  a = h36m.load_file(src, str(cache))
  (entry,) = list(cache.glob("*.npy"))
  entry.write_bytes(b"\x93NUMPY garbage")
  np.testing.assert_array_equal(h36m.load_file(src, str(cache)), a)
