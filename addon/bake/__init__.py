"""Lifted tracks onto an armature: rig access, directly keyed channels, F-curve writing and the IK bake."""
