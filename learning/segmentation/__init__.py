"""Temporal segmentation of demonstrations without (or with few) hand labels.

``metrics.py`` scores predicted segments against labels (MoF, Edit, F1@{10,25,50}).
"""
