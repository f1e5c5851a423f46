import os
import pathlib

import jax
import pytest

jax.config.update("jax_platforms", "cpu")

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHARED_DATA = pathlib.Path(os.environ.get("STYLEPRED_SHARED_DATA", ROOT.parent / "shared" / "data"))


def smoke_config():
  from configs import synthetic
  return synthetic.get_config("smoke")


@pytest.fixture
def smoke():
  return smoke_config()


@pytest.fixture(scope="session")
def h36m_root(tmp_path_factory):
  """The shared Human3.6M archives unpacked once per session (skip when absent)."""
  import tarfile
  src = SHARED_DATA / "h36m"
  archives = sorted(src.glob("h36m-S*.tar.xz"))
  if not archives:
    pytest.skip(f"Human3.6M archives not found under {src} (set STYLEPRED_SHARED_DATA)")
  root = tmp_path_factory.mktemp("h36m")
  for a in archives:
    with tarfile.open(a) as t:
      t.extractall(root, filter="data")
  return root


@pytest.fixture(scope="session")
def h36m_cache(tmp_path_factory):
  return str(tmp_path_factory.mktemp("h36m_cache"))


@pytest.fixture(scope="session")
def stylized_root(tmp_path_factory):
  """The shared Bandai stylized walking archives unpacked once per session (skip when absent)."""
  import tarfile
  src = SHARED_DATA / "stylized"
  archives = sorted(src.glob("bandai*-walk.tar.xz"))
  if not archives:
    pytest.skip(f"stylized BVH archives not found under {src} (set STYLEPRED_SHARED_DATA)")
  root = tmp_path_factory.mktemp("stylized")
  for a in archives:
    with tarfile.open(a) as t:
      t.extractall(root, filter="data")
  return root
