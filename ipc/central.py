"""``python -m ipc.central``: run the bus broker (:class:`ipc.Central`) in the foreground."""

from __future__ import annotations

import argparse
import importlib
import logging
import signal
import sys
from typing import Any

import zmq

from ipc.address import central_address
from ipc.broker import Central
from ipc.permissions import Permissions
from ipc.record import open_recorder
from ipc.recorder import RecordingProcess


def add_arguments(parser: argparse.ArgumentParser, *, address: bool = True) -> None:
    """Add central's options to ``parser`` (``address``: its ``--address`` too; a program
    that hosts central beside modules of its own names the address itself)."""
    if address:
        parser.add_argument(
            "--address",
            help="where to listen (default $SYNDICATE_CENTRAL or tcp://127.0.0.1:1381)",
        )
    parser.add_argument(
        "--record", metavar="FILE", help="record all traffic to FILE (MCAP if it ends in .mcap)"
    )
    parser.add_argument(
        "--types",
        metavar="MODULES",
        default="",
        help="comma-separated Python modules declaring message types, imported so that the "
        "recording can name every field (e.g. simulator.messages,behaviors.messages)",
    )
    parser.add_argument(
        "--log-time",
        choices=("wall", "sim"),
        default="wall",
        help="an MCAP recording's log times: central's clock (wall) or the simulated time "
        "the messages carry (sim: for lockstep runs)",
    )
    parser.add_argument(
        "--annotate",
        metavar="MODULE:NAME",
        action="append",
        default=[],
        help="an annotator adding channels of its own to an MCAP recording (repeatable), "
        "e.g. syndicate.view.foxglove:FoxgloveAnnotator",
    )
    parser.add_argument(
        "--unrecorded",
        metavar="TYPES",
        default="",
        help="comma-separated message names published but not recorded: those another "
        "message recorded holds (e.g. sim.OwnPose, each an entry of sim.Poses)",
    )
    parser.add_argument(
        "--record-in-process",
        action="store_true",
        help="write the recording in central's own process (default: a process of its own, "
        "at a lower priority, so that recording never delays routing)",
    )
    parser.add_argument("--verbose", action="store_true", help="log connects and disconnects")
    parser.add_argument(
        "--insecure",
        action="store_true",
        help="allow an address other hosts can reach, with nothing authenticating peers",
    )
    parser.add_argument(
        "--max-message-mb",
        type=float,
        default=64.0,
        help="the largest frame central takes (MB); a larger one drops its sender's connection",
    )
    parser.add_argument(
        "--permissions",
        metavar="FILE",
        help="a JSON file of who may send what (ipc.Permissions); default: everyone all",
    )
    parser.add_argument(
        "--keys",
        metavar="DIR",
        help="a key folder (syndicate keys): CURVE on, only its public keys let in",
    )


def from_arguments(
    args: argparse.Namespace,
    address: str | None = None,
    *,
    also_at: tuple[str, ...] = (),
    context: zmq.Context | None = None,
) -> Central:
    """The :class:`Central` that the options of :func:`add_arguments` describe, listening at
    ``address`` (default: ``args.address``) and ``also_at``.

    Raises:
        ValueError: an option is wrong; the text names it (``--record: ...``).
    """
    for name in filter(None, args.types.split(",")):
        try:
            importlib.import_module(name)
        except ImportError as exc:
            raise ValueError(f"--types: cannot import {name!r}: {exc}") from None
    try:
        permissions = Permissions.load(args.permissions) if args.permissions else None
    except ValueError as exc:
        raise ValueError(f"--permissions: {exc}") from None
    record: Any = args.record
    try:
        if record and not args.record_in_process:  # a process of its own, niced
            record = RecordingProcess(
                record,
                types=[t for t in args.types.split(",") if t],
                log_time=args.log_time,
                annotate=args.annotate,
            )
        elif record:
            record = open_recorder(record, log_time=args.log_time, annotate=args.annotate)
        elif args.annotate or args.log_time != "wall":
            raise ValueError("--annotate and --log-time need an MCAP recording (FILE.mcap)")
    except ValueError as exc:
        raise ValueError(f"--record: {exc}") from None
    address = address if address is not None else getattr(args, "address", None)
    try:
        return Central(
            address,
            record=record,
            context=context,
            max_message_bytes=int(args.max_message_mb * 1024 * 1024),
            insecure=args.insecure,
            permissions=permissions,
            keys=args.keys,
            also_at=also_at,
            unrecorded=[t for t in args.unrecorded.split(",") if t],
        )
    except (ValueError, zmq.ZMQError) as exc:
        if hasattr(record, "close"):
            record.close()
        raise ValueError(f"cannot listen at {address or central_address()}: {exc}") from None


def main(argv: list[str] | None = None) -> int:
    """``python -m ipc.central``: run central in the foreground until signalled."""
    parser = argparse.ArgumentParser(prog="central", description="Run the bus broker.")
    add_arguments(parser)
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(asctime)s %(name)s %(message)s",
    )
    try:
        central = from_arguments(args)
    except ValueError as exc:
        print(f"central: {exc}", file=sys.stderr)
        return 2

    def _stop(signum: int, frame: object) -> None:
        central.stop()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    print(f"central: listening at {central.address}", flush=True)
    central.run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
