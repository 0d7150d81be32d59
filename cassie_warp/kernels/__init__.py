"""Warp kernels of the environment, one module per MDP role; no environment objects here."""
