"""How the add-on reaches the core, bpy-free: import paths, finding the core's Python, jobs, launching, the warm
worker, numpy.

Importing this package puts the core's folder on ``sys.path`` (``core_path.ensure_importable``), so its modules
import ``sdt_core`` (the protocol, the error family) like any package.
"""

from .core_path import ensure_importable

ensure_importable()
