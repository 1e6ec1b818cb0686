"""Exceptions raised by the bus."""

from __future__ import annotations


class IpcError(Exception):
    """Base class of every error the bus raises."""


class MessageError(IpcError, ValueError):
    """A message or payload does not match its declared type (names message and field)."""


class ConnectError(IpcError):
    """A module could not register with central (not running, or the name is taken)."""


class QueryError(IpcError):
    """A query could not be answered: nobody handles it, or the module asked is gone."""


class QueryTimeout(QueryError, TimeoutError):
    """No reply to a query within its timeout; the text names the message and the module asked."""
