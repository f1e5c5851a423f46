"""Launch entry point; the config and its documentation live in `stylepred_jax/configs/h36m_3d.py`."""
from stylepred_jax.configs.h36m_3d import __doc__, get_config  # noqa: F401
