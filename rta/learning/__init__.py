"""The learning part of rta: the only modules that import torch and stable_baselines3."""
