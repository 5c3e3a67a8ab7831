"""The text files a user gives pyilc (a run configuration, a CSV reference):
UTF-8, with or without the byte-order mark spreadsheet programs write; any
other content is a ConfigError naming the file and where it goes wrong."""

from __future__ import annotations

from pathlib import Path

from .errors import ConfigError


def read_user_text(path: Path | str, what: str) -> str:
    """The text of the file ``path`` (``what`` names it in errors, e.g.
    "config file"), decoded as UTF-8 (a leading byte-order mark dropped).

    Raises
    ------
    ConfigError
        The file is missing, a folder, unreadable or not UTF-8.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{what} {path} does not exist") from None
    except IsADirectoryError:
        raise ConfigError(f"{what} {path} is a folder, not a file") from None
    except OSError as exc:
        raise ConfigError(f"{what} {path} cannot be read: {exc.strerror or exc}") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise ConfigError(f"{what} {path} is not UTF-8 text (byte 0x{data[exc.start]:02x} on line {line}); "
                          "save it as UTF-8") from None
