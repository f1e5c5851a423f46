"""Launch entry point; the config and its documentation live in `stylepred_jax/configs/synthetic.py`."""
from stylepred_jax.configs.synthetic import __doc__, get_config  # noqa: F401
