"""Which samples of a topic belong to its stream: one publisher, stamps that go on (pure).

A topic such as /encoders, /imu or /wheel_cmd carries one stream: the samples of one
publisher, stamped in order, a period apart. A second publisher on it (a duplicated
driver, ``ros2 bag play`` beside a live stack, a second robot on the same domain) or one
stray sample must not move the estimate or the robot. Two gates, each with a reason the
node counts on /diagnostics (docs/faults.md, "Stray and foreign samples"):

* :class:`PublisherGate` keeps the publisher the stream started with. rclpy 7.1.6 gives
  no publisher GID with a message, but it gives the writer's
  ``publication_sequence_number``, which every DDS writer numbers 1, 2, 3, ... on its
  own. The gate follows one such series: a sample whose number does not continue it
  (not after the last one, or more than ``max_step`` after it) comes from another
  publisher and is dropped (``foreign_publisher``). A restarted driver is a new
  publisher: once ``handover`` samples in a row continue one other series with none of
  the followed one between them, that series is followed instead.
* :class:`StampGate` keeps the stamps going on: a sample stamped at or before the
  newest one taken is ``out_of_order``; one stamped more than ``max_gap_s`` after it is
  held (``stamp_jump``) and taken only when the next sample continues from it (a stream
  that resumed after an outage loses that one sample; a single stamp far in the future
  is never taken, and the stream goes on from the newest one taken).
"""

from __future__ import annotations

import math


class PublisherGate:
    """Follows one publisher's sequence numbers (module docstring).

    Args:
        max_step: the largest step of the followed series still taken as its own (the
            samples it may have lost between two, plus one).
        handover: samples in a row of one other series, none of the followed one
            between them, after which that series is followed.

    Example:
        >>> gate = PublisherGate(max_step=100, handover=3)
        >>> [gate.admit(n) for n in (500, 501, 503)]  # the stream, one sample lost
        [True, True, True]
        >>> gate.admit(7), gate.admit(504), gate.foreign  # a second publisher's 7th
        (False, True, 1)
        >>> [gate.admit(n) for n in (1, 2, 3)], gate.handovers  # the driver restarted
        ([False, False, True], 1)
    """

    def __init__(self, max_step: int = 1000, handover: int = 25) -> None:
        if max_step < 1 or handover < 1:
            raise ValueError(f"max_step and handover must be >= 1, got {max_step}, {handover}")
        self.max_step = max_step
        self.handover = handover
        self._last: int | None = None
        self._candidate: int | None = None
        self._run = 0
        #: Samples dropped as another publisher's.
        self.foreign = 0
        #: Times another series was followed instead (a restarted publisher).
        self.handovers = 0

    def _continues(self, last: int | None, number: int) -> bool:
        return last is not None and last < number <= last + self.max_step

    def admit(self, number: int | None) -> bool:
        """True if the sample numbered ``number`` belongs to the followed publisher.

        ``None`` (a middleware that does not number its samples) is always admitted.
        """
        if number is None:
            return True
        if self._last is None or self._continues(self._last, number):
            self._last, self._candidate, self._run = number, None, 0
            return True
        self._run = self._run + 1 if self._continues(self._candidate, number) else 1
        self._candidate = number
        if self._run >= self.handover:
            self._last, self._candidate, self._run = number, None, 0
            self.handovers += 1
            return True
        self.foreign += 1
        return False


class StampGate:
    """Stamps that go on: none repeated or earlier, none far ahead unconfirmed.

    Args:
        max_gap_s: the longest step from the newest stamp taken to a sample taken
            without confirmation, s.

    Example:
        >>> gate = StampGate(max_gap_s=0.1)
        >>> [gate.admit(t) for t in (1.000, 1.004, 1.004, 0.5)]
        ['taken', 'taken', 'out_of_order', 'out_of_order']
        >>> gate.admit(30.0), gate.admit(1.008)  # one far in the future: never taken
        ('stamp_jump', 'taken')
        >>> gate.admit(5.0), gate.admit(5.004)  # the stream resumed after an outage
        ('stamp_jump', 'taken')
    """

    TAKEN = "taken"
    OUT_OF_ORDER = "out_of_order"
    STAMP_JUMP = "stamp_jump"

    def __init__(self, max_gap_s: float) -> None:
        if not (math.isfinite(max_gap_s) and max_gap_s > 0.0):
            raise ValueError(f"max_gap_s must be positive, got {max_gap_s}")
        self.max_gap_s = max_gap_s
        self._newest: float | None = None
        self._held: float | None = None

    @property
    def newest_s(self) -> float | None:
        """The newest stamp taken, s; None before the first."""
        return self._newest

    def admit(self, stamp_s: float) -> str:
        """The outcome for a finite stamp: :attr:`TAKEN`, :attr:`OUT_OF_ORDER` or
        :attr:`STAMP_JUMP`."""
        newest, held = self._newest, self._held
        if newest is not None and stamp_s <= newest:
            return self.OUT_OF_ORDER
        if newest is None or stamp_s - newest <= self.max_gap_s or (
                held is not None and held < stamp_s <= held + self.max_gap_s):
            self._newest, self._held = stamp_s, None
            return self.TAKEN
        self._held = stamp_s
        return self.STAMP_JUMP
