"""Typed message definitions: declare a message once, checked on send and on receive.

A message type is a class with annotated fields, decorated with :func:`message`::

    @message("sim.Pose")
    class Pose:
        robot: str
        x: float          # m
        y: float          # m
        theta: float      # rad

The decorator makes the class a slotted dataclass and attaches a
:class:`MessageSpec` that encodes instances to msgpack (a list of field values
in declaration order) and decodes them back, checking every field against its
declared type. Supported field types: ``bool``, ``int``, ``float`` (an ``int``
is accepted and widened), ``str``, ``bytes``, ``list[T]``, ``tuple[T, ...]``,
``tuple[A, B]``, ``dict[str, T]``, ``T | None``, :class:`enum.Enum`
subclasses (sent by value) and other message classes (nested).

Errors name the message and the field path, e.g.
``MessageError: sim.Pose.x: expected float, got str``.
"""

from __future__ import annotations

import dataclasses
import enum
import types
import typing
from collections.abc import Callable
from typing import Any, TypeVar

import msgpack

from ipc.errors import MessageError

T = TypeVar("T")

_REGISTRY: dict[str, type] = {}


class _Codec:
    """Checks one field's value and converts it to and from its wire form."""

    name = "any"

    def to_wire(self, value: Any, path: str) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def from_wire(self, value: Any, path: str) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError


def _fail(path: str, expected: str, value: Any) -> typing.NoReturn:
    raise MessageError(f"{path}: expected {expected}, got {type(value).__name__} {value!r:.60}")


class _Scalar(_Codec):
    def __init__(self, kind: type) -> None:
        self.kind = kind
        self.name = kind.__name__

    def to_wire(self, value: Any, path: str) -> Any:
        # bool is a subclass of int: a bool where a number is declared is a bug.
        if type(value) is self.kind:
            return value
        if self.kind is float and type(value) is int:
            return float(value)
        if self.kind is float and isinstance(value, float):  # numpy float64 and friends
            return float(value)
        if self.kind is int and isinstance(value, int) and not isinstance(value, bool):
            return int(value)
        _fail(path, self.name, value)

    from_wire = to_wire


class _List(_Codec):
    def __init__(self, item: _Codec, as_tuple: bool) -> None:
        self.item = item
        self.as_tuple = as_tuple
        self.name = f"{'tuple' if as_tuple else 'list'}[{item.name}]"

    def to_wire(self, value: Any, path: str) -> Any:
        if not isinstance(value, list | tuple):
            _fail(path, self.name, value)
        item = self.item
        return [item.to_wire(v, f"{path}[{i}]") for i, v in enumerate(value)]

    def from_wire(self, value: Any, path: str) -> Any:
        if not isinstance(value, list | tuple):
            _fail(path, self.name, value)
        item = self.item
        out = [item.from_wire(v, f"{path}[{i}]") for i, v in enumerate(value)]
        return tuple(out) if self.as_tuple else out


class _FixedTuple(_Codec):
    def __init__(self, items: list[_Codec]) -> None:
        self.items = items
        self.name = f"tuple[{', '.join(c.name for c in items)}]"

    def _check_len(self, value: Any, path: str) -> None:
        if not isinstance(value, list | tuple) or len(value) != len(self.items):
            _fail(path, self.name, value)

    def to_wire(self, value: Any, path: str) -> Any:
        self._check_len(value, path)
        return [c.to_wire(v, f"{path}[{i}]") for i, (c, v) in enumerate(zip(self.items, value))]

    def from_wire(self, value: Any, path: str) -> Any:
        self._check_len(value, path)
        return tuple(
            c.from_wire(v, f"{path}[{i}]") for i, (c, v) in enumerate(zip(self.items, value))
        )


class _Dict(_Codec):
    def __init__(self, item: _Codec) -> None:
        self.item = item
        self.name = f"dict[str, {item.name}]"

    def to_wire(self, value: Any, path: str) -> Any:
        if not isinstance(value, dict):
            _fail(path, self.name, value)
        out = {}
        for k, v in value.items():
            if type(k) is not str:
                _fail(f"{path} key", "str", k)
            out[k] = self.item.to_wire(v, f"{path}[{k!r}]")
        return out

    def from_wire(self, value: Any, path: str) -> Any:
        if not isinstance(value, dict):
            _fail(path, self.name, value)
        out = {}
        for k, v in value.items():
            if type(k) is not str:
                _fail(f"{path} key", "str", k)
            out[k] = self.item.from_wire(v, f"{path}[{k!r}]")
        return out


class _Optional(_Codec):
    def __init__(self, inner: _Codec) -> None:
        self.inner = inner
        self.name = f"{inner.name} | None"

    def to_wire(self, value: Any, path: str) -> Any:
        return None if value is None else self.inner.to_wire(value, path)

    def from_wire(self, value: Any, path: str) -> Any:
        return None if value is None else self.inner.from_wire(value, path)


class _Enum(_Codec):
    def __init__(self, kind: type[enum.Enum]) -> None:
        self.kind = kind
        self.name = kind.__name__

    def to_wire(self, value: Any, path: str) -> Any:
        if not isinstance(value, self.kind):
            _fail(path, self.name, value)
        return value.value

    def from_wire(self, value: Any, path: str) -> Any:
        try:
            return self.kind(value)
        except (ValueError, TypeError):
            _fail(path, f"a value of {self.name}", value)


class _Nested(_Codec):
    def __init__(self, kind: type) -> None:
        self.kind = kind
        self.name = kind.__name__

    def to_wire(self, value: Any, path: str) -> Any:
        if not isinstance(value, self.kind):
            _fail(path, self.name, value)
        return spec_of(self.kind).to_list(value, path)

    def from_wire(self, value: Any, path: str) -> Any:
        return spec_of(self.kind).from_list(value, path)


class _Any(_Codec):
    """A field typed ``Any``: any msgpack-able value, passed through unchecked."""

    def to_wire(self, value: Any, path: str) -> Any:
        return value

    def from_wire(self, value: Any, path: str) -> Any:
        return value


def _codec_for(tp: Any, where: str) -> _Codec:
    if tp is Any:
        return _Any()
    if tp in (bool, int, float, str, bytes):
        return _Scalar(tp)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return _Enum(tp)
    if isinstance(tp, type) and hasattr(tp, "__ipc__"):
        return _Nested(tp)
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        if len(rest) == 1 and len(args) == 2:
            return _Optional(_codec_for(rest[0], where))
        raise TypeError(f"{where}: only 'T | None' unions are supported, got {tp!r}")
    if origin is list and len(args) == 1:
        return _List(_codec_for(args[0], where), as_tuple=False)
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        return _List(_codec_for(args[0], where), as_tuple=True)
    if origin is tuple and args:
        return _FixedTuple([_codec_for(a, where) for a in args])
    if origin is dict and len(args) == 2 and args[0] is str:
        return _Dict(_codec_for(args[1], where))
    raise TypeError(f"{where}: unsupported field type {tp!r}")


class MessageSpec:
    """The wire description of one message type: its name, fields and codecs."""

    def __init__(self, name: str, cls: type, priority: int) -> None:
        self.name = name
        self.cls = cls
        self.priority = priority
        self.topic = name.encode()
        hints = typing.get_type_hints(cls)
        self.fields = [f.name for f in dataclasses.fields(cls)]
        self.codecs = [_codec_for(hints[f], f"{name}.{f}") for f in self.fields]
        self.layout = tuple((f, c.name) for f, c in zip(self.fields, self.codecs))
        self._pairs = list(zip(self.fields, self.codecs))

    def to_list(self, obj: Any, path: str | None = None) -> list[Any]:
        """Check ``obj`` field by field and return its wire list."""
        base = path or self.name
        return [c.to_wire(getattr(obj, f), f"{base}.{f}") for f, c in self._pairs]

    def from_list(self, data: Any, path: str | None = None) -> Any:
        """Build an instance from a wire list, checking every field."""
        base = path or self.name
        if not isinstance(data, list) or len(data) != len(self._pairs):
            n = len(data) if isinstance(data, list) else type(data).__name__
            raise MessageError(f"{base}: expected {len(self._pairs)} fields, got {n}")
        obj = object.__new__(self.cls)
        for (f, c), v in zip(self._pairs, data):
            object.__setattr__(obj, f, c.from_wire(v, f"{base}.{f}"))
        return obj

    def encode(self, obj: Any) -> bytes:
        """Check ``obj`` and pack it to bytes."""
        if type(obj) is not self.cls:
            raise MessageError(f"{self.name}: expected a {self.cls.__name__}, got {type(obj)!r}")
        return msgpack.packb(self.to_list(obj), use_bin_type=True)

    def decode(self, payload: bytes) -> Any:
        """Unpack and check a payload; raise :class:`MessageError` if it does not fit."""
        try:
            data = msgpack.unpackb(payload, raw=False, strict_map_key=False)
        except Exception as exc:  # msgpack raises several unrelated types
            raise MessageError(f"{self.name}: undecodable payload ({exc})") from None
        return self.from_list(data)


def message(name: str | None = None, *, priority: int = 0) -> Callable[[type[T]], type[T]]:
    """Declare a message type.

    Args:
        name: the name on the bus (default: the class name). Names are global:
            declaring another layout under a name already taken raises TypeError.
        priority: the default dispatch priority at receivers (higher first).

    Returns:
        A decorator that turns the class into a slotted dataclass with an
        ``__ipc__`` :class:`MessageSpec`.
    """

    def wrap(cls: type[T]) -> type[T]:
        dc = cls if dataclasses.is_dataclass(cls) else dataclasses.dataclass(slots=True)(cls)
        msg_name = name or cls.__name__
        spec = MessageSpec(msg_name, dc, priority)
        old = _REGISTRY.get(msg_name)
        if old is not None and spec_of(old).layout != spec.layout:
            raise TypeError(
                f"message name {msg_name!r} is already declared with fields {spec_of(old).layout}"
            )
        dc.__ipc__ = spec  # type: ignore[attr-defined]
        _REGISTRY[msg_name] = dc
        return dc

    return wrap


def spec_of(msg_type: type | Any) -> MessageSpec:
    """The :class:`MessageSpec` of a message class or instance."""
    spec = getattr(msg_type, "__ipc__", None)
    if not isinstance(spec, MessageSpec):
        raise TypeError(f"{msg_type!r} is not a message type (declare it with @ipc.message)")
    return spec


def lookup(name: str) -> type | None:
    """The message class declared under ``name``, or None."""
    return _REGISTRY.get(name)


def registered() -> dict[str, type]:
    """A copy of the name -> class table of every declared message type."""
    return dict(_REGISTRY)
