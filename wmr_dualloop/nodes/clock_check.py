"""What to set when a node's clock and the stamps it receives are on different time bases.

A node drops a message stamped far from its clock (:mod:`..core.stamps`); when that is because
the robot stamps with the system clock while the node runs on ``/clock`` (or the reverse), or
two machines' clocks disagree, the user deserves to be told, in the one line that reports the
first such drop, which clock each side runs on and what to set.
"""

SIMULATED_BELOW = 1e8   # s: stamps below about three years since the epoch are simulated time
TOLERANCE = 1.0         # s of disagreement before warning


def _describe(seconds):
    if seconds < SIMULATED_BELOW:
        return f'simulated time (t = {seconds:.1f} s)'
    return f'system time ({seconds:.0f} s since the epoch)'


def clock_advice(stamp_s, now_s, use_sim_time, what):
    """The warning for stamps at ``stamp_s`` seen by a node at ``now_s``, or None."""
    if abs(stamp_s - now_s) <= TOLERANCE:
        return None
    node = 'simulated time from /clock (use_sim_time true)' if use_sim_time \
        else 'the system clock (use_sim_time false)'
    simulated = stamp_s < SIMULATED_BELOW
    if use_sim_time and now_s == 0.0:
        fix = 'nothing has arrived on /clock: publish it, or set use_sim_time:=false'
    elif simulated and not use_sim_time:
        fix = 'set use_sim_time:=true (and have the simulator publish /clock)'
    elif not simulated and use_sim_time:
        fix = 'set use_sim_time:=false'
    else:
        fix = 'synchronise the two clocks (e.g. chrony)'
    return (f'{what} stamps are on {_describe(stamp_s)} but this node runs on {node}, '
            f'{abs(stamp_s - now_s):.1f} s apart: {fix}')
