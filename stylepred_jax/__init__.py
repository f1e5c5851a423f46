"""stylepred_jax: stylized human motion prediction in JAX/Flax.

A reimplementation of Zhong, Hu & Xia, "Spatial-temporal modeling for
prediction of stylized human motion" (Neurocomputing 2022), with the field's
baselines and evaluation protocols.
"""
__version__ = "0.1.0"
