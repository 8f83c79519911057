"""Every error the tools raise: bags, scenarios and runs.

The CLI maps :class:`BagInputError` and :class:`ScenarioError` to exit code 2 and
:class:`RunError` to exit code 1, each as one line on stderr.
"""

from __future__ import annotations


class BagError(Exception):
    """Base class of the bag tools' errors."""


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


class ScenarioError(ValueError):
    """A scenario file that cannot be run; the message names the bad key (exit code 2)."""


class RunError(RuntimeError):
    """A run could not start or lost a node; the message says which (exit code 1)."""
