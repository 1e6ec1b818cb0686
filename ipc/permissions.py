"""Who may send what on the bus: per-topic publish rights, and the clock's one source.

Central enforces a :class:`Permissions` table (``Central(permissions=...)``,
``syndicate central --permissions FILE``). A module's name is bound to its
connection (:mod:`ipc.protocol`), and, with CURVE on, to its key
(:mod:`ipc.auth`), so a right given to a name is a right given to that one
process.

- ``publish``: topic -> the module names (``fnmatch`` patterns) that may send
  a message of it, published or asked as a query. A topic not listed is open
  to every module. A message refused is dropped and counted
  (``Central.refused``, by sender).
- ``clock``: the module whose simulated time is the system's (the simulator).
  No other module may publish :class:`ipc.ClockTick`, and no data message
  from another may carry a simulated time later than the latest the clock's
  source has sent: its time fields cannot move anyone's clock.

- ``subjects``: topic -> :class:`Subject`: a message of it is *for* the one named in
  one of its fields (the robot a velocity is for), and only the senders named after that
  subject may send it (``{}.controller`` for robot ``b``: ``b.controller`` alone). So a
  right given to one robot's controller is not a right over every robot. Central reads
  the field from the message itself (the index in its declaration); a message whose
  field is not a name is refused.

The file form is JSON::

    {"publish": {"sim.Velocity": ["*.controller"], "sim.Stop": ["leader"]},
     "subjects": {"sim.Velocity": {"field": 0, "senders": ["{}.controller"]}},
     "clock": "simulator"}
"""

from __future__ import annotations

import fnmatch
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

CLOCK_TOPIC = "ipc.ClockTick"


@dataclass(frozen=True)
class Subject:
    """Whom a message is for, and who may send it for them.

    Args:
        field: the index of the field (in the message's declaration) that names the subject.
        senders: ``fnmatch`` patterns in which ``{}`` stands for the subject's name.
    """

    field: int
    senders: tuple[str, ...]

    def __post_init__(self) -> None:
        if not isinstance(self.field, int) or isinstance(self.field, bool) or self.field < 0:
            raise ValueError(f"permissions: a subject's field is an index >= 0, got {self.field!r}")
        if isinstance(self.senders, str) or not all(
            isinstance(p, str) and "{}" in p for p in self.senders
        ):
            raise ValueError(
                "permissions: a subject's senders are patterns with '{}' for the subject, "
                f"got {self.senders!r}"
            )

    def allows(self, name: str, subject: str) -> bool:
        """Whether module ``name`` may send a message for ``subject``."""
        return any(fnmatch.fnmatchcase(name, p.replace("{}", subject)) for p in self.senders)


@dataclass(frozen=True)
class Permissions:
    """A permission table (see the module's docstring).

    Args:
        publish: topic -> name patterns allowed to send it.
        clock: the name of the clock's source, or None (any module's time is taken).
        subjects: topic -> whom its messages are for and who may send them for them.
    """

    publish: dict[str, tuple[str, ...]] = field(default_factory=dict)
    clock: str | None = None
    subjects: dict[str, Subject] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for topic, names in self.publish.items():
            if not isinstance(topic, str) or not topic:
                raise ValueError(f"permissions: a topic must be a non-empty string, got {topic!r}")
            if isinstance(names, str) or not all(isinstance(n, str) and n for n in names):
                raise ValueError(
                    f"permissions: publish[{topic!r}] must be a list of module names "
                    f"(fnmatch patterns), got {names!r}"
                )
        if self.clock is not None and (not isinstance(self.clock, str) or not self.clock):
            raise ValueError(f"permissions: clock must be a module name, got {self.clock!r}")

    @property
    def restricted(self) -> dict[str, tuple[str, ...]]:
        """Every restricted topic with its senders (the clock's topic included)."""
        table = {t: tuple(n) for t, n in self.publish.items()}
        if self.clock is not None:
            table[CLOCK_TOPIC] = (self.clock,)
        return table

    def allows(self, name: str, topic: str) -> bool:
        """Whether module ``name`` may send a message of ``topic``."""
        patterns = self.restricted.get(topic)
        return patterns is None or any(fnmatch.fnmatchcase(name, p) for p in patterns)

    def to_json(self) -> dict[str, Any]:
        """The file form (:meth:`load` reads it back)."""
        data: dict[str, Any] = {"publish": {t: list(n) for t, n in self.publish.items()}}
        if self.subjects:
            data["subjects"] = {
                t: {"field": s.field, "senders": list(s.senders)} for t, s in self.subjects.items()
            }
        if self.clock is not None:
            data["clock"] = self.clock
        return data

    def save(self, path: str | Path) -> Path:
        """Write the file form to ``path``."""
        path = Path(path)
        path.write_text(json.dumps(self.to_json(), indent=2) + "\n")
        return path

    @classmethod
    def load(cls, path: str | Path) -> Permissions:
        """Read a permissions file.

        Raises:
            ValueError: naming the file and the field, for a file that is not JSON, an
                unknown key, or a field of the wrong type.
        """
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: cannot read a permissions file: {exc}") from None
        if not isinstance(data, dict):
            raise ValueError(f"{path}: a permissions file is a JSON object")
        unknown = set(data) - {"publish", "clock", "subjects"}
        if unknown:
            raise ValueError(
                f"{path}: unknown key(s) {sorted(unknown)} (known: 'publish', 'subjects', 'clock')"
            )
        publish = data.get("publish", {})
        if not isinstance(publish, dict):
            raise ValueError(f"{path}: 'publish' must be an object of topic -> module names")
        subjects = data.get("subjects", {})
        if not isinstance(subjects, dict) or not all(
            isinstance(v, dict) and set(v) == {"field", "senders"} for v in subjects.values()
        ):
            raise ValueError(
                f"{path}: 'subjects' must be an object of topic -> "
                '{"field": INDEX, "senders": [PATTERN, ...]}'
            )
        try:
            return cls(
                {t: tuple(n) if isinstance(n, list) else n for t, n in publish.items()},
                data.get("clock"),
                {
                    t: Subject(
                        v["field"],
                        tuple(v["senders"]) if isinstance(v["senders"], list) else v["senders"],
                    )
                    for t, v in subjects.items()
                },
            )
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None
