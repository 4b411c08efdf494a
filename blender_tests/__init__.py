"""Tests that run inside real Blender (3.4 binary and the 5.0 bpy module); run them with blender_tests/run.py."""
