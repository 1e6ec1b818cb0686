"""behaviors: closed-loop behaviors, the robot controller and the group motion primitives.

Under construction: see the project's issues. Nothing is exported yet.
"""
