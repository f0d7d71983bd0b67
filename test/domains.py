"""ROS domain ids for the node tests, apart between the processes that run at once.

Each test module that starts ROS takes a domain in its own range, ``domain_id(first,
count)``: ``first + pid % count`` in one process. Under pytest-xdist (``-n N``, the workers
named ``gw0``, ``gw1``, ...) the modules of worker ``k`` take only the domains of that range
equal to ``k`` modulo ``N``, so that two modules running at the same time never share a
domain, whatever their ranges; the modules of one worker run one after the other, as in a
single process.
"""

import os


def domain_id(first, count):
    """Return a domain in ``[first, first + count)`` for this process (see the module)."""
    workers = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1') or 1)
    worker = os.environ.get('PYTEST_XDIST_WORKER', '')
    if workers <= 1 or not worker.startswith('gw'):
        return first + os.getpid() % count
    k = int(worker[2:]) % workers
    mine = [d for d in range(first, first + count) if d % workers == k]
    if not mine:
        raise ValueError(f'no domain of worker {k} of {workers} in [{first}, {first + count})')
    return mine[os.getpid() % len(mine)]
