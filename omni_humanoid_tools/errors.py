"""Errors raised by the bag tools; the CLI maps :class:`BagInputError` to exit code 2."""

from __future__ import annotations


class BagError(Exception):
    """Base class of every error raised by :mod:`omni_humanoid_tools`."""


class BagInputError(BagError):
    """Bad input from the user: a missing directory, not a bag, an unknown topic, ..."""


class BagExistsError(BagInputError):
    """The output bag directory already exists; bags are never overwritten."""


class NotABagError(BagInputError):
    """A path is not a readable rosbag2 bag directory or MCAP file."""


class MessageDefinitionError(BagError):
    """A ``.msg`` definition could not be found or parsed."""


class CdrError(BagError):
    """A CDR buffer is shorter than its message definition requires."""
