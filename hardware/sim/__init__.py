"""Motor simulators and the virtual brick."""
