"""Drake LeafSystems: the servo's projection, estimation and control, and the Meshcat view."""
