"""torch's intra-op thread count for a block of work, restored after it.

Written here because torch offers only the process-wide ``torch.set_num_threads``. The loop runs
one episode per worker process and ``tlfd reproduce`` as many workers as cores, so a small network
on two threads in each of two processes spins against the other (a live SRL window cost 165-210 ms
on two threads and 51-64 ms on one, two such processes at once on the 2-core machine). The work
that runs inside an executor's job (a live decision, a leave-one-out fold) therefore runs on one
thread, whatever the number of workers, so that its results do not depend on them either.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """Run the block on ``threads`` torch threads, then restore the count it had."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)
