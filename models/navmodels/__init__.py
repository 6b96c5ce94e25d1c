"""Training, export and evaluation of nav-node's flight network (see models/README.md)."""
