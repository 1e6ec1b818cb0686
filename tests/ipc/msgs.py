"""Message types shared by the bus tests and their peer processes."""

from __future__ import annotations

import enum

import ipc


class Mode(enum.Enum):
    IDLE = "idle"
    MOVING = "moving"


@ipc.message("test.Point")
class Point:
    x: float
    y: float


@ipc.message("test.Ping")
class Ping:
    n: int
    text: str = ""


@ipc.message("test.Pong")
class Pong:
    n: int
    by: str = ""


@ipc.message("test.Hop")
class Hop:
    n: int


@ipc.message("test.Done")
class Done:
    n: int


@ipc.message("test.Rich")
class Rich:
    name: str
    count: int
    ratio: float
    flag: bool
    blob: bytes
    path: list[Point]
    tags: tuple[str, ...]
    pair: tuple[int, str]
    table: dict[str, float]
    mode: Mode
    maybe: int | None = None
