"""simulator: the pymunk 2D world of robots and parts.

Under construction: see the project's issues. Nothing is exported yet.
"""
