"""How the add-on reaches the core, bpy-free: import paths, the core Python, jobs, the warm worker, numpy."""
