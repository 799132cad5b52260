"""Real-time priority for a node's process: the inner loop keeps its period beside busy
processes.

``realtime_priority: N`` (force_controller, plant_sim) puts every thread of the process (the
executor's and the middleware's receive threads; threads started later inherit it) under
``SCHED_FIFO`` at priority N, so a CPU-bound process of normal priority no longer delays the
answer to a measurement by its time slice. Linux allows it with ``CAP_SYS_NICE`` or an
``RLIMIT_RTPRIO`` of at least N; where it is refused, the node says so once at start-up and
runs at normal priority.
"""

import os


def use_realtime_priority(priority, logger):
    """Apply ``priority`` (0: nothing) to the process's threads; whether it was applied."""
    if priority <= 0:
        return False
    try:
        threads = [int(tid) for tid in os.listdir('/proc/self/task')]
        for tid in threads:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as exc:
        why = getattr(exc, 'strerror', None) or str(exc)
        logger.warning(f'realtime_priority {priority}: refused by the system ({why}; it needs '
                       'CAP_SYS_NICE or an RLIMIT_RTPRIO of at least that): running at normal '
                       'priority')
        return False
    logger.info(f'realtime_priority {priority}: SCHED_FIFO for the {len(threads)} threads of '
                'the process')
    return True
