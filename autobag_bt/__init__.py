"""autobag-bt: the AutoBag bag-opening controller as a py_trees behaviour tree."""

__version__ = "0.1.0"
