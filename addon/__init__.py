"""The Blender add-on. So far: the Blender-version compatibility layer (compat.py); the panel and operators follow."""
