"""Platform4DOF: physics of the 4-DOF driving-simulator platform (pure Python core) and its FMU."""
