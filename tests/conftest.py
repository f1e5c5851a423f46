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
