"""Temporal segmentation of demonstrations without (or with few) hand labels (``tlfd segment``).

``metrics.py`` scores predicted segments against labels (MoF, Edit, F1@{10,25,50});
``features.py`` the per-frame features of an episode (each video decoded once); ``segmenter.py``
the methods' contract and what they share (the robot's action log, runs to segments, a sticky
Viterbi); one module a method: ``oracle.py``, ``few_shot.py``, ``label_free.py``; ``io.py`` the
segments folder on disk (``tlfd-segments``); ``run.py`` segments a dataset; ``evaluate.py`` scores
a segments folder. Its layer is above perception (it reads videos with perception's readers) and
below the policies.
"""
