"""Material plugins of multiphase-mps (import name ``mps_materials``).

This folder holds the material *definitions* a user copies and edits (one TOML file each: model
name and parameters with units) and the *models* that ship with the project. The models are
registered through the entry-point group ``multiphase_mps.materials`` in ``pyproject.toml``, the
same way a third-party package adds its own, so the plugin path runs on every install.
"""
