"""tdl: the task-description executive (task trees, constraints, monitors, exceptions).

Under construction: see the project's issues. Nothing is exported yet.
"""
