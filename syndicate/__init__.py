"""syndicate: the multi-robot system (robots, world, leader, assembly, launcher, CLI)."""

__version__ = "0.1.0"
