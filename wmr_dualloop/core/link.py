"""A seeded model of the outer-to-inner link: delay and loss, for fault studies.

The paper ran its outer loop on a workstation over Wi-Fi and names packet loss and latency as
why its errors did not converge to zero. Message n (counted from 0) is lost with probability
``loss`` and otherwise delayed by ``delay + U(0, jitter)``; both draws come from
``numpy.random.default_rng([seed, n])``, so a run is reproducible and the same message meets
the same fate in the headless runner and in the ROS graph.
"""

import dataclasses

import numpy as np

from .validation import Validated, spec


@dataclasses.dataclass(frozen=True)
class LinkConfig(Validated):
    """Impairment of the desired-velocity link (all zero: a perfect link)."""

    delay: float = spec('fixed delay of every message [s]', 0.0, lo=0.0, hi=10.0)
    jitter: float = spec('extra uniform random delay, up to [s]', 0.0, lo=0.0, hi=10.0)
    loss: float = spec('probability that a message is lost', 0.0, lo=0.0, hi=1.0, hi_open=True)
    seed: int = spec('seed of the loss and jitter draws', 0, kind=int, lo=0, hi=2 ** 31 - 1)

    @property
    def impaired(self):
        """Whether the link changes anything."""
        return self.delay > 0 or self.jitter > 0 or self.loss > 0


class Link:
    """Decides each message's fate in order."""

    def __init__(self, config: LinkConfig):
        self.config = config
        self.sent = 0
        self.lost = 0

    def transmit(self, stamp):
        """Arrival time of the next message stamped ``stamp``, or None when it is lost."""
        cfg = self.config
        rng = np.random.default_rng([cfg.seed, self.sent])
        self.sent += 1
        lost, extra = rng.random(), rng.random()
        if lost < cfg.loss:
            self.lost += 1
            return None
        return stamp + cfg.delay + cfg.jitter * extra
