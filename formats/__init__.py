"""The on-disk contracts between the parts: the dataset format and the one atomic writer.

``sim`` writes datasets and ``learning`` reads them; both import this package and nothing of
each other. It depends on numpy only.
"""
