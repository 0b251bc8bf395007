"""User CSV files (``--commands``, ``--data``) read as a stream: at most :data:`MAX_FILE_BYTES`, UTF-8 (with or
without Excel's byte-order mark), ASCII numbers only, and no line of the file ever quoted whole in a message."""

import array
import codecs
import csv
import re
from collections.abc import Callable, Iterator

from pneumanip.errors import ConfigError, quote

MAX_FILE_BYTES = 16 << 20
"""The largest user file read (``--params``, ``--commands``, ``--data``)."""

CHUNK = 1 << 20

_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|[+-]?(nan|inf|infinity)", re.ASCII | re.IGNORECASE)


def number(text: str) -> float:
    """The float ``text`` writes in ASCII (digits, a point, an exponent; nan and inf), else ValueError; not
    Python's wider ``float`` syntax (``1_000``, non-ASCII digits, surrounding spaces are allowed only as
    spaces)."""
    s = text.strip(" \t")
    if not _NUMBER.fullmatch(s):
        raise ValueError(text)
    return float(s)


def _lines(f, flag: str, path: str, limit: int) -> Iterator[str]:
    decoder = codecs.getincrementaldecoder("utf-8-sig")()
    total, rest = 0, ""
    while True:
        try:
            chunk = f.read(CHUNK)
        except OSError as exc:
            raise ConfigError(f"{flag} {path}: cannot read it ({exc.strerror or exc})") from None
        total += len(chunk)
        if total > limit:
            raise ConfigError(f"{flag} {path}: larger than {limit >> 20} MiB; a CSV file of t_s,<column>,... "
                              "rows is expected")
        try:
            text = rest + decoder.decode(chunk, final=not chunk)
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{flag} {path}: not UTF-8 text (byte {total - len(chunk) + exc.start} is "
                              f"0x{exc.object[exc.start]:02x}); save it as UTF-8 CSV") from None
        *lines, rest = text.split("\n")
        for line in lines:
            yield line + "\n"
        if not chunk:
            if rest:
                yield rest
            return


def rows(path: str, flag: str, limit: int = MAX_FILE_BYTES) -> Iterator[tuple[int, list[str]]]:
    """``(line number, fields)`` for each row of the CSV file at ``path`` that is not blank or a ``#`` comment;
    ConfigError naming ``flag`` and the file where it cannot be read, is larger than ``limit`` bytes, is not
    UTF-8 or not CSV."""
    try:
        f = open(path, "rb")  # noqa: SIM115  (closed below, also when the caller stops early)
    except OSError as exc:
        raise ConfigError(f"{flag} {path}: cannot read it ({exc.strerror or exc})") from None
    with f:
        reader = csv.reader(_lines(f, flag, path, limit))
        while True:
            try:
                r = next(reader)
            except StopIteration:
                return
            except csv.Error as exc:
                raise ConfigError(f"{flag} {path}: line {reader.line_num} is not CSV ({str(exc)[:80]})") from None
            if r and not r[0].lstrip().startswith("#"):
                yield reader.line_num, r


def number_rows(stream, head: list[str], where: str, wrong_width: Callable[[int, int, list], str],
                until: Callable[[array.array], bool] | None = None) -> array.array:
    """Every field of the rows ``stream`` still holds (:func:`rows`' pairs, the header read) as a number, row after
    row in one flat array. A field that is not a number is a ConfigError naming ``where``, its line and column;
    a row of another width than ``head``, the ConfigError ``wrong_width(n, line, row)`` says (``n`` counts the
    data rows from 1). ``until(values)`` true stops the read after the row just read."""
    values = array.array("d")
    for n, (i, r) in enumerate(stream, start=1):
        if len(r) != len(head):
            raise ConfigError(wrong_width(n, i, r))
        for k, text in enumerate(r):
            try:
                values.append(number(text))
            except ValueError:
                raise ConfigError(f"{where}: line {i}, column {quote(head[k])}: {quote(text)} is not a number "
                                  "(ASCII digits, a point, an exponent)") from None
        if until is not None and until(values):
            break
    return values


__all__ = ["MAX_FILE_BYTES", "number", "number_rows", "rows"]
