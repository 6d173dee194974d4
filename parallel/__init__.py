"""Running work across processes and machines: the executors, and the lock that keeps two runs out of one output folder."""
