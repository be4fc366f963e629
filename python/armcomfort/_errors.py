"""armcomfort's exceptions. Every error raised by the package is an :class:`Error`; where
Python code expects a built-in class, the exception is that class too (``except
FileNotFoundError`` and ``except ValueError`` work). Messages are the ones the
``armcomfort`` command prints: they name the file, channel, marker or option, and what to do.
"""

import builtins


class Error(Exception):
    """Base class of every armcomfort error."""


class FileNotFoundError(Error, builtins.FileNotFoundError):
    """An input file (recording, subject, strength profile or model) does not exist."""


class OptionError(Error, ValueError):
    """An unknown option, a bad option value, or an argument of the wrong shape or dtype."""


class InputError(Error, ValueError):
    """A recording that cannot be read or solved (damaged file, no marker channel, markers
    that fit no arm, ...)."""


class OutputError(Error, OSError):
    """An output that cannot be written (it exists and ``force`` was not given, no space,
    ...); nothing half-written is left behind."""


class Interrupted(Error):
    """A conversion stopped by a signal; its partial output was removed."""


class InternalError(Error):
    """A bug inside armcomfort (a Rust panic), reported as an exception instead of an
    abort."""
