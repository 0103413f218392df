"""An iterator run one item ahead in a background thread: while the caller works on one item, the next is being
made. For the chunks of a streamed CSV (:mod:`deltarod.core.stream`): numpy's CSV parser releases the GIL, so the
next chunk is parsed while the model computes on this one and its rows are formatted.

The caller sees what it would see without: the same items in the same order, and an error met making an item raised
when that item is asked for (nothing is lost, nothing is raised early). Closing the iterator early (a ``break``, an
error in the caller) stops the thread before the close returns, so that the source's own clean-up (a file closed in
its ``finally``) has run."""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterator
from typing import TypeVar

T = TypeVar("T")

#: Seconds between checks, by a thread waiting on the other, of whether it should stop.
_POLL = 0.05


class _Done:
    """The source's end (``error`` None) or the error it raised."""

    def __init__(self, error: BaseException | None) -> None:
        self.error = error


def ahead(source: Iterator[T], depth: int = 1) -> Iterator[T]:
    """The items of ``source``, each made in a background thread while the caller holds the one before (at most
    ``depth`` made and not yet taken)."""
    items: queue.Queue[T | _Done] = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def put(item: T | _Done) -> bool:
        while not stop.is_set():
            try:
                items.put(item, timeout=_POLL)
                return True
            except queue.Full:
                continue
        return False

    def run() -> None:
        try:
            for item in source:
                if not put(item):
                    return
        except BaseException as exc:  # noqa: BLE001 - handed to the caller, raised there
            put(_Done(exc))
            return
        finally:
            close = getattr(source, "close", None)
            if close is not None and stop.is_set():
                close()  # the source stopped early: its clean-up runs in the thread that ran it
        put(_Done(None))

    worker = threading.Thread(target=run, name="deltarod-prefetch", daemon=True)
    worker.start()
    try:
        while True:
            item = items.get()
            if isinstance(item, _Done):
                if item.error is not None:
                    raise item.error
                return
            yield item
    finally:
        stop.set()
        worker.join()
