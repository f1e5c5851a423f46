"""Launch entry point; the config and its documentation live in `stylepred_jax/configs/h36m.py`."""
from stylepred_jax.configs.h36m import __doc__, get_config  # noqa: F401
