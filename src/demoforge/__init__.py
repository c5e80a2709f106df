"""demoforge: robot demonstration augmentation with LLM-annotated key poses (LLM Trainer)."""

from demoforge.compat import make_torchvision_importable

__all__ = ["__version__", "make_torchvision_importable"]

__version__ = "0.1.0"
