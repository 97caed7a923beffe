"""Rigid planar test objects (docs/model.md §2): shapes, the T1–T10 library, object files."""
from handopt.objects.io import ObjectFileError, load_object_file, shape_from_dict
from handopt.objects.library import BUILTIN_IDS, BUILTIN_NAMES, builtin
from handopt.objects.shapes import Shape

__all__ = ["Shape", "builtin", "BUILTIN_IDS", "BUILTIN_NAMES", "load_object_file",
           "ObjectFileError", "shape_from_dict"]
