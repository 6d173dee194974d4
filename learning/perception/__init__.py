"""Perception: what a robot's camera and microphone give a policy, and how windows are labelled.

``window.py`` holds the input of every observer (frames, sound, their times, and nothing else);
``observer.py`` the observer base class; ``labels.py`` the window-labelling rule that makes training
labels from a dataset's segments (used by offline evaluation and the live oracle alike);
``confusion.py`` the confusion matrices of window classifiers.
"""
