"""Human3.6M: parsing, cache, the SRNN windows and the published zero-velocity row."""
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from numeric_text import numeric_rows
from stylepred_jax.data import h36m, textparse

PUBLISHED_ZERO_VELOCITY = {   # Martinez et al. 2017, Table 1 (docs/protocols.md)
    "walking": [0.39, 0.68, 0.99, 1.15, 1.35, 1.32],
    "eating": [0.27, 0.48, 0.73, 0.86, 1.04, 1.38],
    "smoking": [0.26, 0.48, 0.97, 0.95, 1.02, 1.69],
}


def _write(path, rows):
  path.parent.mkdir(parents=True, exist_ok=True)
  path.write_text("\n".join(rows) + "\n")


def _row(v=0.5, n=99):
  return ",".join([str(v)] * n)


def test_parse_reports_file_and_line(tmp_path):
  p = tmp_path / "S1" / "walking_1.txt"
  _write(p, [_row(), _row(n=98)])
  with pytest.raises(h36m.H36MFileError, match=r"walking_1\.txt, line 2: expected 99 .* found 98"):
    h36m.parse_text(p)
  _write(p, [_row(), _row(), _row().replace("0.5", "abc", 1)])
  with pytest.raises(h36m.H36MFileError, match=r"line 3: non-numeric value 'abc'"):
    h36m.parse_text(p)
  _write(p, [_row(), _row().replace("0.5", "nan", 1)])
  with pytest.raises(h36m.H36MFileError, match=r"line 2: NaN, Inf or a value beyond the sanity bound"):
    h36m.parse_text(p)
  with pytest.raises(h36m.H36MFileError, match=r"S9/eating_2\.txt: file not found"):
    h36m.load_file(tmp_path / "S9" / "eating_2.txt")


@st.composite
def _h36m_texts(draw):
  rows = []
  for row in draw(numeric_rows(99, (",", ", ", " ,"))):
    rows.append(row)
    if draw(st.booleans()):
      rows.append(draw(st.sampled_from(["", "  ", "\t"])))
  end = draw(st.sampled_from(["\n", "\r\n", "\r"]))
  return end.join(rows) + draw(st.sampled_from(["", end]))


def _outcome(path, fast):
  try:
    return "parsed", h36m.parse_text(path, fast=fast).tobytes()
  except h36m.H36MFileError as e:
    return "error", str(e)


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=_h36m_texts())
def test_fast_parse_equals_the_line_by_line_parse(tmp_path, text):
  """`parse_text`'s numpy path (`textparse.plain_table`) against its line-by-line path on
  plain tables and on tables with the tokens either path could take differently: the same
  array, or the same error (which only the line-by-line path raises)."""
  p = tmp_path / "t.txt"
  p.write_bytes(text.encode("utf-8"))
  assert _outcome(p, True) == _outcome(p, False)


def test_fast_parse_takes_plain_files_and_leaves_the_rest():
  plain = "\n".join([_row(-0.25)] * 3) + "\n\n"
  table = textparse.plain_table(plain, 99, ",")
  assert table is not None and table.shape == (3, 99) and (table == -0.25).all()
  for bad in ("nan", "1e7", "1_0", "", "0x1"):
    text = plain.replace("-0.25", bad, 1)
    assert textparse.plain_table(text, 99, ",") is None, bad
  assert textparse.plain_table(plain, 98, ",") is None
  assert textparse.plain_table("\n \n", 99, ",") is None


def test_cache_roundtrips_bit_exactly_and_invalidates(tmp_path):
  p = tmp_path / "S1" / "walking_1.txt"
  rng = np.random.default_rng(0)
  _write(p, [",".join(f"{x:.7f}" for x in r) for r in rng.normal(size=(30, 99))])
  cache = str(tmp_path / "cache")
  parsed = h36m.parse_text(p)
  cold = h36m.load_file(p, cache)
  assert len(os.listdir(cache)) == 1
  warm = h36m.load_file(p, cache)
  assert warm.dtype == np.float32 and np.array_equal(warm.view(np.uint32), parsed.view(np.uint32))
  assert np.array_equal(cold, parsed)
  _write(p, [_row(1.25)] * 4)                        # the file changes
  os.utime(p, ns=(10**18, 10**18))
  again = h36m.load_file(p, cache)
  assert again.shape == (4, 99) and np.all(again == 1.25)
  assert len(os.listdir(cache)) == 1                 # stale entry removed


def test_srnn_indices_follow_martinez():
  got = h36m.srnn_start_indices(1000, 1200, 8)
  rng = np.random.RandomState(1234567890)
  want = [(1 + i % 2, rng.randint(16, (1000 if i % 2 == 0 else 1200) - 150)) for i in range(8)]
  assert got == want


def test_missing_dataset_dir_is_named(tmp_path):
  with pytest.raises(h36m.H36MFileError, match="dataset directory not found"):
    h36m.load_sequences(tmp_path / "nope", [5], ["walking"])


@pytest.mark.data
def test_fast_parse_equals_the_line_by_line_parse_on_real_files(h36m_root):
  for name in ("S1/walking_1.txt", "S5/eating_2.txt", "S11/smoking_1.txt"):
    text = (h36m_root / name).read_text()
    assert textparse.plain_table(text, h36m.NUM_COLS, ",") is not None, name    # the fast path
    fast, slow = h36m.parse_text(h36m_root / name), h36m.parse_text(h36m_root / name, fast=False)
    assert fast.dtype == slow.dtype == np.float32
    assert np.array_equal(fast.view(np.uint32), slow.view(np.uint32)), name


@pytest.mark.data
def test_srnn_test_windows(h36m_root, h36m_cache):
  w = h36m.srnn_test_windows(h36m_root, "walking", cache_dir=h36m_cache)
  assert w.shape == (8, 75, 99) and w.dtype == np.float32
  full = h36m.downsample(h36m.parse_text(h36m_root / "S5" / "walking_1.txt"))
  sub, start = h36m.srnn_start_indices(len(full), 10**6, 1)[0]
  np.testing.assert_array_equal(w[0], full[start:start + 75])
  w256 = h36m.srnn_test_windows(h36m_root, "walking", num=256, cache_dir=h36m_cache)
  assert w256.shape == (256, 75, 99)
  np.testing.assert_array_equal(w256[:8], w)
  with pytest.raises(h36m.H36MFileError, match=r"S5/discussion_1\.txt"):
    h36m.srnn_test_windows(h36m_root, "discussion", cache_dir=h36m_cache)


@pytest.mark.data
def test_srnn_windows_from_the_dataset_equal_the_windows_read_from_the_files(h36m_root, h36m_cache):
  """The protocol cuts its windows from the dataset it is given; they are the files' windows
  bit for bit (root velocity from the window alone), one-hot columns carried along."""
  import ml_collections
  from stylepred_jax.data.pipeline import with_label_one_hot
  cfg = ml_collections.ConfigDict(dict(root=str(h36m_root), actions=("walking", "eating"),
                                       cache_dir=h36m_cache, train_subjects=(5,), val_subjects=(),
                                       test_subjects=(5,)))
  ds = h36m.build(cfg)
  for a in ("walking", "eating"):
    files = h36m.srnn_test_windows(h36m_root, a, num=16, cache_dir=h36m_cache)
    got, sub = h36m.srnn_windows(ds, a, num=16)
    np.testing.assert_array_equal(got, np.stack([h36m.with_root_velocity(x) for x in files]))
    assert list(sub) == [1, 2] * 8
  oh, _ = h36m.srnn_windows(with_label_one_hot(ds), "eating", num=16)
  np.testing.assert_array_equal(oh[..., :102], got)
  np.testing.assert_array_equal(oh[..., 102:], np.tile([0.0, 1.0], (16, 75, 1)))
  with pytest.raises(h36m.H36MFileError, match=r"S5/smoking_1, S5/smoking_2 not among"):
    h36m.srnn_windows(ds, "smoking")


@pytest.mark.data
def test_zero_velocity_reproduces_published_numbers(h36m_root, h36m_cache, tmp_path):
  """The whole evaluation chain (load, 25 Hz, seeds, conversion, scoring) against the published row (docs/protocols.md)."""
  import json
  from stylepred_jax.configs import h36m as h36m_config
  from stylepred_jax import experiment
  c = h36m_config.get_config()
  c.model.name = "zero_velocity"
  c.data.root = str(h36m_root)
  c.data.cache_dir = h36m_cache
  exp = experiment.setup(c)
  assert len(exp.norm.kept[exp.norm.kept < 99]) == 54          # 54 of 99 dims vary
  res = experiment.evaluate(exp, str(tmp_path))["sets"]["srnn8"]
  for action, want in PUBLISHED_ZERO_VELOCITY.items():
    got = res["labels"][action]["zero_velocity"]["mean"]
    assert [round(x, 2) for x in got] == want, (action, got)
  with open(tmp_path / "eval" / "results.json") as f:
    saved = json.load(f)
  assert saved["protocol"] == "srnn" and saved["methods"] == ["zero_velocity"]
  s = saved["sets"]["srnn8"]
  assert s["horizons_ms"] == [80, 160, 320, 400, 560, 1000]
  walk = s["labels"]["walking"]["zero_velocity"]
  assert walk["n"] == 8 and walk["n_clusters"] == 2 and len(walk["ci95"]) == 6
  # S5 discussion, directions, sittingdown, waiting are missing here: listed, not fatal.
  assert {m["action"] for m in s["missing"]} == {"discussion", "directions", "sittingdown", "waiting"}
  assert (tmp_path / "eval" / "results.md").read_text().count("| walking |") == 1
