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

A number may declare its range, checked on send and on receive like its type:
``Annotated[float, Range(lo, hi)]``, or :data:`Finite` for any finite float. NaN and the
infinities are outside every range. A message with a value outside is refused whole (on
receive: dropped and counted by sender, :attr:`ipc.Module.refused_by_sender`)::

    @message("sim.Velocity")
    class Velocity:
        vx: Finite            # m/s
        speed: Annotated[float, Range(0.0, 10.0)]

Errors name the message and the field path, e.g.
``MessageError: sim.Pose.x: expected float, got str``.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import sys
import threading
import types
import typing
from collections.abc import Callable
from typing import Annotated, Any, TypeVar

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


@dataclasses.dataclass(frozen=True)
class Range:
    """The bounds of a number field (inclusive): ``Annotated[float, Range(lo, hi)]``.
    Either bound may be infinite; the value itself must always be finite."""

    lo: float = -math.inf
    hi: float = math.inf

    def __post_init__(self) -> None:
        if not self.lo <= self.hi:
            raise TypeError(f"a range needs lo <= hi, got {self.lo}, {self.hi}")


Finite = Annotated[float, Range()]
"""A float that must be finite (no NaN, no infinity)."""


class _Ranged(_Scalar):
    """A number within a :class:`Range` (finite whatever the bounds)."""

    def __init__(self, kind: type, bounds: Range) -> None:
        super().__init__(kind)
        # Infinite bounds as the largest finite floats: one comparison each way then
        # refuses NaN (no comparison holds) and the infinities alike.
        self.lo = max(bounds.lo, -sys.float_info.max)
        self.hi = min(bounds.hi, sys.float_info.max)
        self.bounds = bounds
        self.name = f"{kind.__name__} in [{bounds.lo}, {bounds.hi}]"

    def to_wire(self, value: Any, path: str) -> Any:
        value = super().to_wire(value, path)
        if not self.lo <= value <= self.hi:
            b = self.bounds
            want = "a finite number" if b == Range() else f"a finite number in [{b.lo}, {b.hi}]"
            raise MessageError(f"{path}: expected {want}, got {value!r}")
        return value

    from_wire = to_wire


class _List(_Codec):
    def __init__(self, item: _Codec, as_tuple: bool) -> None:
        self.item = item
        self.as_tuple = as_tuple
        self.name = f"{'tuple' if as_tuple else 'list'}[{item.name}]"

    # Each item is checked without its path first (an f-string an item was most of a long
    # list's cost); only when one fails is the list gone over again, with paths, for the
    # error to name the item.
    def to_wire(self, value: Any, path: str) -> Any:
        if not isinstance(value, list | tuple):
            _fail(path, self.name, value)
        item = self.item.to_wire
        try:
            return [item(v, "") for v in value]
        except MessageError:
            return [item(v, f"{path}[{i}]") for i, v in enumerate(value)]

    def from_wire(self, value: Any, path: str) -> Any:
        if not isinstance(value, list | tuple):
            _fail(path, self.name, value)
        item = self.item.from_wire
        # A list of messages calls their decoder itself: one call an item, not two.
        fast = self.item.kind.__ipc__.from_list if isinstance(self.item, _Nested) else item
        try:
            out = [fast(v, "") for v in value]
        except MessageError:
            out = [item(v, f"{path}[{i}]") for i, v in enumerate(value)]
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
        if type(value) is not self.kind and not isinstance(value, self.kind):
            _fail(path, self.name, value)
        return self.kind.__ipc__.to_list(value, path)

    def from_wire(self, value: Any, path: str) -> Any:
        return self.kind.__ipc__.from_list(value, path)


class _Any(_Codec):
    """A field typed ``Any``: any msgpack-able value, passed through unchecked."""

    def to_wire(self, value: Any, path: str) -> Any:
        return value

    def from_wire(self, value: Any, path: str) -> Any:
        return value


def _codec_for(tp: Any, where: str) -> _Codec:
    if tp is Any:
        return _Any()
    if typing.get_origin(tp) is Annotated:
        base, *meta = typing.get_args(tp)
        inner = _codec_for(base, where)
        bounds = [m for m in meta if isinstance(m, Range)]
        if not bounds:
            return inner
        if not (isinstance(inner, _Scalar) and inner.kind in (int, float)):
            raise TypeError(f"{where}: a Range applies to an int or a float, not {base!r}")
        return _Ranged(inner.kind, bounds[0])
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

    def __init__(self, name: str, cls: type, priority: int, hold: bool = True) -> None:
        self.name = name
        self.cls = cls
        self.priority = priority
        self.hold = hold
        self.topic = name.encode()
        if not 0 < len(self.topic) <= 255:
            raise TypeError(f"message name {name!r} must be 1 to 255 bytes long")
        self.topic_field = bytes((len(self.topic),)) + self.topic
        hints = typing.get_type_hints(cls, include_extras=True)
        self.fields = [f.name for f in dataclasses.fields(cls)]
        self.codecs = [_codec_for(hints[f], f"{name}.{f}") for f in self.fields]
        self.layout = tuple((f, c.name) for f, c in zip(self.fields, self.codecs))
        self.to_list, self.from_list = _compile(self)

    def encode(self, obj: Any) -> bytes:
        """Check ``obj`` and pack it to bytes."""
        if type(obj) is not self.cls:
            raise MessageError(f"{self.name}: expected a {self.cls.__name__}, got {type(obj)!r}")
        return pack(self.to_list(obj))

    def decode(self, payload: bytes) -> Any:
        """Unpack and check a payload; raise :class:`MessageError` if it does not fit."""
        try:
            data = _unpack(payload)
        except Exception as exc:  # msgpack raises several unrelated types
            raise MessageError(f"{self.name}: undecodable payload ({exc})") from None
        return self.from_list(data)


_packers = threading.local()
_KEEP_PACKER_BYTES = 1 << 20  # a packer whose buffer grew past this is not kept


def pack(data: Any) -> bytes:
    """``msgpack.packb(data, use_bin_type=True)``, with this thread's packer reused.

    ``packb`` makes a packer (and its buffer) per call: 0.87 us for a pose's fields on this
    machine, against 0.25 us for a packer kept. One per thread, as a packer is not safe
    to share; one that raises is left empty (msgpack resets it) and is used again. One
    that packed something large is let go, so that its grown buffer is not kept.
    """
    try:
        packer = _packers.packer
    except AttributeError:
        packer = _packers.packer = msgpack.Packer(use_bin_type=True)
    packed = packer.pack(data)
    if len(packed) > _KEEP_PACKER_BYTES:
        del _packers.packer
    return packed


def _unpack(payload: bytes) -> Any:
    return msgpack.unpackb(payload, raw=False, strict_map_key=False)


def _compile(spec: MessageSpec) -> tuple[Callable[..., list[Any]], Callable[..., Any]]:
    """Generate the checking encoder and decoder of a message type (as dataclasses does
    for ``__init__``): one function each, with a fast path for exact scalar types, which
    makes a small message about three times cheaper than a loop over codec objects."""
    env: dict[str, Any] = {
        "cls": spec.cls,
        "NAME": spec.name,
        "N": len(spec.fields),
        "_bad": _bad_length,
        "_new": object.__new__,
        "_set": object.__setattr__,
    }
    enc = ["def to_list(obj, path=None):"]
    dec = [
        "def from_list(data, path=None):",
        "    if type(data) is not list or len(data) != N:",
        "        _bad(data, path or NAME, N)",
    ]
    names = []
    for i, (f, c) in enumerate(zip(spec.fields, spec.codecs)):
        env[f"c{i}"] = c
        v = f"v{i}"
        names.append(v)
        where = f"(path or NAME) + {'.' + f!r}"
        enc.append(f"    {v} = obj.{f}")
        if isinstance(c, _Ranged):  # the type's fast path, and the bounds beside it
            env[f"t{i}"], env[f"lo{i}"], env[f"hi{i}"] = c.kind, c.lo, c.hi
            test = f"type({v}) is not t{i} or not lo{i} <= {v} <= hi{i}"
            enc.append(f"    if {test}: {v} = c{i}.to_wire({v}, {where})")
            dec_line = f"    if {test}: {v} = c{i}.from_wire({v}, {where})"
        elif isinstance(c, _Scalar):
            env[f"t{i}"] = c.kind
            enc.append(f"    if type({v}) is not t{i}: {v} = c{i}.to_wire({v}, {where})")
            dec_line = f"    if type({v}) is not t{i}: {v} = c{i}.from_wire({v}, {where})"
        elif isinstance(c, _Any):
            dec_line = ""
        else:
            enc.append(f"    {v} = c{i}.to_wire({v}, {where})")
            dec_line = f"    {v} = c{i}.from_wire({v}, {where})"
        if dec_line:
            dec.append(dec_line)
    enc.append(f"    return [{', '.join(names)}]")
    if names:
        dec.insert(3, f"    {', '.join(names)}, = data")
    dec.append("    obj = _new(cls)")
    frozen = spec.cls.__dataclass_params__.frozen  # type: ignore[attr-defined]
    for f, v in zip(spec.fields, names):
        dec.append(f"    _set(obj, {f!r}, {v})" if frozen else f"    obj.{f} = {v}")
    dec.append("    return obj")
    exec("\n".join(enc) + "\n\n" + "\n".join(dec), env)
    return env["to_list"], env["from_list"]


def _bad_length(data: Any, where: str, n: int) -> typing.NoReturn:
    got = f"{len(data)} fields" if isinstance(data, list) else type(data).__name__
    raise MessageError(f"{where}: expected a list of {n} fields, got {got}")


def message(
    name: str | None = None, *, priority: int = 0, hold: bool = True
) -> Callable[[type[T]], type[T]]:
    """Declare a message type.

    Args:
        name: the name on the bus (default: the class name). Names are global:
            declaring another layout under a name already taken raises TypeError.
        priority: the default dispatch priority at receivers (higher first).
        hold: while central is lost, a module holds what it publishes of this type and
            sends it once central is back (True, the default: task spawns, results,
            requests), or drops it and counts it (False: what is stale by then, such as
            poses, velocity commands and clock ticks; :attr:`ipc.Module.stale_dropped`).

    Returns:
        A decorator that turns the class into a slotted dataclass with an
        ``__ipc__`` :class:`MessageSpec`.
    """

    def wrap(cls: type[T]) -> type[T]:
        dc = cls if dataclasses.is_dataclass(cls) else dataclasses.dataclass(slots=True)(cls)
        msg_name = name or cls.__name__
        spec = MessageSpec(msg_name, dc, priority, hold)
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
