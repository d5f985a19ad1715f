"""Legacy-add-on helper: make the repository's `native` package importable.

Only used when this package is linked into Blender's scripts/addons from a repository checkout
(the folder beside it holds `native/`). The extension zip does not contain this file: there
`native` is a subpackage imported relatively.
"""
import os
import sys

_root = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))
if os.path.isfile(os.path.join(_root, "native", "__init__.py")) and _root not in sys.path:
    sys.path.append(_root)
