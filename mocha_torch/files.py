"""Reading the text files the commands are pointed at (config files, saved sets, the JSON and CSV
files of a run), and writing files, with errors that name the file."""

from __future__ import annotations

import contextlib
import csv
from pathlib import Path

MAX_TEXT_BYTES = 64 * 2**20
"""A longer file is refused unread: no config file or saved set comes near it, and a device such
as /dev/zero never ends."""


def read_text(path: str | Path) -> str:
    """The UTF-8 text of `path` (a UnicodeDecodeError where it is not), refused past MAX_TEXT_BYTES."""
    with open(path, "rb") as f:
        data = f.read(MAX_TEXT_BYTES + 1)
    if len(data) > MAX_TEXT_BYTES:
        raise ValueError(f"{path} holds more than {MAX_TEXT_BYTES >> 20} MiB: it is no text file of mocha-torch; "
                         f"check the path")
    return data.decode("utf-8")


@contextlib.contextmanager
def reading(path: str | Path, fix: str):
    """Whatever goes wrong while reading and interpreting `path` (not UTF-8, not JSON, a missing
    key, a value of another type) becomes one ValueError that names the file and says `fix`."""
    try:
        yield
    except (ValueError, KeyError, IndexError, TypeError, AttributeError, csv.Error) as e:
        raise ValueError(f"{path} is damaged or not what mocha-torch writes there ({type(e).__name__}: "
                         f"{str(e)[:200]}); {fix}") from None


@contextlib.contextmanager
def writing(path: str | Path):
    """An OSError raised while writing `path` names it. Python names the file where open() fails,
    not where a write does (a full disk: ENOSPC), and every command's error names its file."""
    try:
        yield
    except OSError as e:
        if not e.filename:
            e.filename = str(path)
        raise


def write_bytes(path: str | Path, data: bytes) -> None:
    with writing(path):
        Path(path).write_bytes(data)


def write_text(path: str | Path, text: str) -> None:
    """`text` as UTF-8 in `path`."""
    write_bytes(path, text.encode("utf-8"))


def append_line(path: str | Path, line: str) -> None:
    """One line at the end of `path` (a JSONL file), written at once."""
    with writing(path), open(path, "a") as f:
        f.write(line + "\n")
