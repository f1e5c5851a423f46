"""BVH reader/writer, forward kinematics and the stylized frame conversion."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation as R

from numeric_text import numeric_rows
from stylepred_jax.data import bvh, stylized

GOOD = """HIERARCHY
ROOT Hips
{
\tOFFSET 0.0 0.0 0.0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Spine
\t{
\t\tOFFSET 0.0 10.0 0.0
\t\tCHANNELS 3 Xrotation Yrotation Zrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0.0 5.0 0.0
\t\t}
\t}
\tJOINT Leg
\t{
\t\tOFFSET 3.0 -1.0 0.0
\t\tCHANNELS 3 Yrotation Zrotation Xrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0.0 -8.0 0.0
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.0333333
1 2 3 10 20 30 5 0 0 0 45 0
1.5 2 3 12 20 30 6 0 0 0 46 1
2 2 3 14 20 30 7 0 0 0 47 2
"""


def _bad(tmp_path, text, name="bad.bvh"):
  p = tmp_path / name
  p.write_text(text)
  return p


def test_reads_hierarchy_and_motion(tmp_path):
  m = bvh.read(_bad(tmp_path, GOOD, "good.bvh"))
  assert m.joint_names == ["Hips", "Spine", "Leg"] and m.parents == [-1, 0, 0]
  np.testing.assert_array_equal(m.offsets[2], [3, -1, 0])
  assert m.rotation_order(0) == "ZXY" and m.rotation_order(1) == "XYZ" and m.rotation_order(2) == "YZX"
  assert m.values.shape == (3, 12) and m.frame_time == pytest.approx(1 / 30, rel=1e-5)
  np.testing.assert_array_equal(m.end_sites[1], [0, 5, 0])


def test_accepts_crlf_tabs_trailing_spaces(tmp_path):
  text = GOOD.replace("\n", "  \r\n").replace("\t", "\t \t")
  m = bvh.read(_bad(tmp_path, text, "crlf.bvh"))
  np.testing.assert_array_equal(m.values, bvh.read(_bad(tmp_path, GOOD, "g.bvh")).values)


@pytest.mark.parametrize("mutate,match", [
    (lambda t: t.replace("Frames: 3", "Frames: 4"), r"bad\.bvh, line \d+: 'Frames: 4' but the file has 3 frame rows"),
    (lambda t: t.replace("1.5 2 3 12 20 30 6 0 0 0 46 1", "1.5 2 3 12 20 30 6 0 0 0 46"),
     r"line 29: expected 12 numbers for frame 2 \(12 channels\), found 11"),
    (lambda t: t.replace("1.5 2 3 12", "1.5 2 x3 12"), r"line 29: non-numeric value 'x3'"),
    (lambda t: t.replace("1.5 2 3 12", "1.5 2 nan 12"), r"line 29: NaN or Inf"),
    (lambda t: t.replace("2 2 3 14", "2 2 inf 14"), r"line 30: NaN or Inf"),
    (lambda t: t.replace("\t\t}\n\t}\n\tJOINT Leg", "\t\t}\n\tJOINT Leg", 1),
     r"unbalanced braces: MOTION before joint"),
    (lambda t: t.replace("MOTION", "}\nMOTION"), r"unbalanced braces: '\}' without a matching"),
    (lambda t: t.replace("OFFSET 0.0 10.0 0.0", "OFFSET 0.0 10.0"), r"line 8: expected 3 numbers for OFFSET"),
    (lambda t: t.replace("CHANNELS 3 Xrotation", "CHANNELS 4 Xrotation"), r"CHANNELS says 4 channels but lists 3"),
    (lambda t: t.replace("Yrotation Zrotation Xrotation", "Yrotation Zrotation Wrotation"), r"unknown channel 'Wrotation'"),
    (lambda t: t.replace("Frame Time: 0.0333333", "Frame Time: abc"), r"non-numeric value 'abc' in Frame Time"),
    (lambda t: t.replace("HIERARCHY", "HIERARCH"), r"line 1: expected 'HIERARCHY'"),
    (lambda t: t.split("MOTION")[0], r"unexpected end of file, expected MOTION"),
])
def test_rejects_broken_files_naming_file_and_line(tmp_path, mutate, match):
  with pytest.raises(bvh.BVHError, match=match):
    bvh.read(_bad(tmp_path, mutate(GOOD)))


def _outcome(text, fast):
  try:
    m = bvh.parse(text, "x.bvh", fast=fast)
    return "parsed", m.values.shape, m.values.tobytes()
  except bvh.BVHError as e:
    return "error", str(e)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(rows=numeric_rows(12, (" ", "\t", "  ")))
def test_fast_motion_block_equals_the_line_by_line_parse(rows):
  """The motion block through numpy (`textparse.plain_table`) against the line-by-line
  reader, on plain rows and rows with the tokens either could take differently: the same
  values, or the same error (which only the line-by-line reader raises)."""
  head = GOOD[:GOOD.index("Frames:")]
  text = head + f"Frames: {len(rows)}\nFrame Time: 0.0333333\n" + "\n".join(rows) + "\n"
  assert _outcome(text, True) == _outcome(text, False)


@pytest.mark.data
def test_fast_motion_block_equals_the_line_by_line_parse_on_real_files(stylized_root):
  files = sorted(stylized_root.rglob("*.bvh"))
  for path in files[::40]:
    fast, slow = bvh.read(path), bvh.read(path, fast=False)
    assert fast.values.dtype == slow.values.dtype == np.float64
    assert np.array_equal(fast.values.view(np.uint64), slow.values.view(np.uint64)), path


def test_missing_file_is_named(tmp_path):
  with pytest.raises(bvh.BVHError, match=r"nope\.bvh: file not found"):
    bvh.read(tmp_path / "nope.bvh")


def test_forward_kinematics_against_scipy(tmp_path):
  m = bvh.read(_bad(tmp_path, GOOD, "g.bvh"))
  pos = bvh.forward_kinematics(m)
  for f in range(3):
    root_r = R.from_euler("ZXY", m.values[f, 3:6], degrees=True)
    np.testing.assert_allclose(pos[f, 0], m.values[f, :3], atol=1e-12)
    np.testing.assert_allclose(pos[f, 1], m.values[f, :3] + root_r.apply([0, 10, 0]), atol=1e-9)
    np.testing.assert_allclose(pos[f, 2], m.values[f, :3] + root_r.apply([3, -1, 0]), atol=1e-9)


@st.composite
def hierarchies(draw):
  n = draw(st.integers(1, 7))
  parents = [-1] + [draw(st.integers(0, k - 1)) for k in range(1, n)]
  # Depth-first order: re-number so every subtree is contiguous.
  children = {k: [c for c in range(n) if parents[c] == k] for k in range(n)}
  order = []
  def dfs(k):
    order.append(k)
    for c in children[k]:
      dfs(c)
  dfs(0)
  new = {old: i for i, old in enumerate(order)}
  parents = [-1] + [new[parents[old]] for old in order[1:]]
  orders = ["".join(p) for p in ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")]
  floats = st.floats(-500, 500, allow_nan=False, width=64)
  chans = []
  for k in range(n):
    o = draw(st.sampled_from(orders))
    rot = tuple(f"{a}rotation" for a in o)
    pos = ("Xposition", "Yposition", "Zposition")
    if k == 0 or draw(st.booleans()):
      chans.append(pos + rot if draw(st.booleans()) else rot + pos if k else pos + rot)
    else:
      chans.append(rot)
  frames = draw(st.integers(1, 4))
  nch = sum(len(c) for c in chans)
  values = np.array(draw(st.lists(floats, min_size=frames * nch, max_size=frames * nch))).reshape(frames, nch)
  offsets = np.array(draw(st.lists(floats, min_size=3 * n, max_size=3 * n))).reshape(n, 3)
  leaves = [k for k in range(n) if not children[order[k]]]
  ends = {k: np.array(draw(st.lists(floats, min_size=3, max_size=3))) for k in leaves}
  return bvh.BVHMotion([f"j{k}" for k in range(n)], parents, offsets, chans, ends,
                       draw(st.floats(0.001, 0.1)), values)


@settings(max_examples=40, deadline=None)
@given(hierarchies())
def test_random_valid_hierarchies_roundtrip_exactly(tmp_path_factory, m):
  p = tmp_path_factory.mktemp("h") / "m.bvh"
  bvh.write(m, p)
  back = bvh.read(p)
  assert back.joint_names == m.joint_names and back.parents == m.parents
  assert back.channels == [tuple(c) for c in m.channels]
  assert np.array_equal(back.values, m.values) and np.array_equal(back.offsets, m.offsets)
  assert back.frame_time == m.frame_time
  assert all(np.array_equal(back.end_sites[k], v) for k, v in m.end_sites.items())
  np.testing.assert_array_equal(bvh.forward_kinematics(back), bvh.forward_kinematics(m))


def _spinning_clip(frames=120, fps=120.0):
  """Root walks and spins about Y by 6 deg/frame (Euler channels wrap at +-180)."""
  t = np.arange(frames)
  yaw = (6.0 * t + 180.0) % 360.0 - 180.0
  vals = np.zeros((frames, 12))
  vals[:, 0] = 0.5 * t
  vals[:, 1] = 90 + np.sin(t / 7)
  vals[:, 5] = yaw                                # Yrotation of the root (ZXY order)
  vals[:, 6:9] = np.stack([20 * np.sin(t / 9), 10 * np.cos(t / 5), 5 * np.sin(t / 3)], 1)
  vals[:, 9:12] = np.stack([30 * np.sin(t / 11), 0 * t, 15 * np.cos(t / 4)], 1)
  return bvh.BVHMotion(["Hips", "Spine", "Leg"], [-1, 0, 0],
                       np.array([[0, 0, 0], [0, 10, 0], [3, -1, 0]], float),
                       [("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
                        ("Xrotation", "Yrotation", "Zrotation"), ("Yrotation", "Zrotation", "Xrotation")],
                       {1: np.array([0, 5.0, 0]), 2: np.array([0, -8.0, 0])}, 1.0 / fps, vals)


def test_spinning_clip_gives_continuous_expmaps_and_roundtrips():
  m = _spinning_clip()
  assert np.abs(np.diff(m.values[:, 5])).max() > 300      # the channel itself wraps
  frames, layout = stylized.to_frames(m, fps=120.0, dtype=np.float64)
  assert layout.joint_names == ("Hips", "Spine", "Leg") and frames.shape == (120, 6 + 9)
  step = np.linalg.norm(np.diff(frames[:, 6:9], axis=0), axis=1)
  assert step.max() < 0.2                                  # ~6 degrees per frame, no 2 pi flips
  back = stylized.from_frames(frames, layout, m, fps=120.0)
  np.testing.assert_allclose(bvh.forward_kinematics(back), bvh.forward_kinematics(m), atol=1e-5)
  # Root velocity is the finite difference of root position at the frame rate.
  np.testing.assert_allclose(frames[1:, 3], np.diff(frames[:, 0]) * 120.0, atol=1e-9)


@pytest.mark.parametrize("src_fps,frames,want", [(120.0, 121, 26), (30.0, 31, 26), (60.0, 90, 38)])
def test_resampling_lengths_and_smoothness(src_fps, frames, want):
  m = _spinning_clip(frames, src_fps)
  out, _ = stylized.to_frames(m, fps=25.0, dtype=np.float64)
  assert len(out) == want
  # Positions are linear in time: x = 0.5 * source frame index = 0.5 * src_fps * t.
  np.testing.assert_allclose(out[:, 0], 0.5 * src_fps * np.arange(want) / 25.0, atol=1e-9)
  step = np.linalg.norm(np.diff(out[:, 6:], axis=0), axis=1)
  assert step.max() < 0.2 * src_fps / 25.0 + 1e-6
  # Slerp at the target times equals the rotation at those times (yaw linear in time).
  yaw = np.deg2rad(6.0 * src_fps * np.arange(want) / 25.0)
  got = R.from_rotvec(out[:, 6:9]).as_euler("ZXY")[:, 2]
  np.testing.assert_allclose(np.cos(got - yaw), 1.0, atol=1e-9)


def test_dropping_static_joints_is_recorded():
  m = _spinning_clip()
  m.values[:, 9:12] = [1.0, 2.0, 3.0]                      # Leg never moves
  frames, layout = stylized.to_frames(m, fps=120.0, dtype=np.float64)
  assert layout.joint_names == ("Hips", "Spine")
  back = stylized.from_frames(frames, layout, m, fps=120.0)
  np.testing.assert_allclose(back.values[:, 9:12], m.values[:, 9:12])
  np.testing.assert_allclose(bvh.forward_kinematics(back), bvh.forward_kinematics(m), atol=1e-5)


def test_naming_rules():
  assert stylized.parse_name("dataset-2_walk_not-confident_012.bvh", stylized.NAMING["bandai"]) == \
      {"content": "walk", "style": "not-confident", "id": "012"}
  assert stylized.parse_name("angry_normal walking_01.bvh", stylized.NAMING["xia"])["style"] == "angry"
  with pytest.raises(ValueError, match=r"config\.data\.naming.*\(\?P<style>"):
    stylized.list_clips(".", r"(?P<x>\w+)\.bvh", None)
