"""Importers of maps made in other tools (``mdmp import FORMAT MAP --out SCENE.yaml``).

- ``namosim``: namosim's SVG scenarios (walls, movable obstacles, robot and goal).
"""
