"""The library's version: part of every pretrained model's cache key."""
__version__ = "0.2.0"
