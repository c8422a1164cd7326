"""Worlds: a floor plan, articulated objects placed in it with their states, and the mounted robot."""
