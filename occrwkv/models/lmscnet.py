"""LMSCNet (Roldao et al. 2020; reference notes 5), sharing SCONet's decoder code."""
from .sconet import LMSCNet

__all__ = ["LMSCNet"]
