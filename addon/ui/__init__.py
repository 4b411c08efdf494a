"""What the user sees and clicks: the panel, the scene settings, the preferences and the operators."""
