"""Models, chosen by `config.model.name` from the registry (`models/registry.py`).

Built in: `stylepred` (the paper), `seq2seq` (Martinez), `tprnn` (Chiu et al.),
`zero_velocity`, `constant_velocity`. Adding one is a module with a
`@register_model` builder (docs/extending.md).
"""
from stylepred_jax.models.registry import (ModelSpec, build_model, example_input, from_block,  # noqa: F401
                                           init_params, is_trainable, known_models, model_spec,
                                           param_shapes, register_model)
# The built-in models register themselves on import (after the registry exists).
from stylepred_jax.models import baselines, rnn_baselines, simlpe, stylepred  # noqa: F401,E402
