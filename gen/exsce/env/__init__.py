"""Environments: FloorPlan DSL (v1/v2) → plan model → geometry → artefacts (mesh, map, worlds, JSON-LD)."""
