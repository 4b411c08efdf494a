"""USD export of an animated character: extraction from Blender and the choice of writer."""
