"""Legitimate variants of a file parse to the same values in both text readers (docs/data.md):
a UTF-8 byte-order mark, CRLF or CR line ends, trailing spaces, blank lines, no final newline."""
import numpy as np
import pytest

from stylepred_jax.data import bvh, h36m
from test_bvh import GOOD

VARIANTS = {
    "bom": lambda t: "\ufeff" + t,
    "crlf": lambda t: t.replace("\n", "\r\n"),
    "cr": lambda t: t.replace("\n", "\r"),
    "trailing_spaces": lambda t: t.replace("\n", "  \n"),
    "blank_lines_at_end": lambda t: t + "\n\n",
    "no_final_newline": lambda t: t.rstrip("\n"),
    "bom_and_crlf": lambda t: "\ufeff" + t.replace("\n", "\r\n"),
}


def _h36m_text():
  rng = np.random.default_rng(0)
  rows = rng.normal(size=(6, 99))
  return "\n".join(",".join(f"{v:.6f}" for v in r) for r in rows) + "\n"


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_h36m_reader_variants_match_the_original(tmp_path, name):
  text = _h36m_text()
  (tmp_path / "orig.txt").write_text(text, encoding="utf-8", newline="")
  (tmp_path / "var.txt").write_text(VARIANTS[name](text), encoding="utf-8", newline="")
  np.testing.assert_array_equal(h36m.parse_text(tmp_path / "var.txt"), h36m.parse_text(tmp_path / "orig.txt"))


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_bvh_reader_variants_match_the_original(tmp_path, name):
  (tmp_path / "orig.bvh").write_text(GOOD, encoding="utf-8", newline="")
  (tmp_path / "var.bvh").write_text(VARIANTS[name](GOOD), encoding="utf-8", newline="")
  a, b = bvh.read(tmp_path / "orig.bvh"), bvh.read(tmp_path / "var.bvh")
  assert a.joint_names == b.joint_names and a.parents == b.parents
  np.testing.assert_array_equal(a.values, b.values)
  np.testing.assert_array_equal(a.offsets, b.offsets)
  assert a.frame_time == b.frame_time


def test_other_encodings_are_still_refused_with_the_offset(tmp_path):
  (tmp_path / "latin.txt").write_bytes(_h36m_text().encode("ascii") + "é\n".encode("latin-1"))
  with pytest.raises(h36m.H36MFileError, match=r"not ASCII text \(byte 0xe9"):
    h36m.parse_text(tmp_path / "latin.txt")
