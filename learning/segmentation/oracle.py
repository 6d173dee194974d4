"""The oracle: every episode's own labels, copied (the yardstick the other methods are scored against)."""

from __future__ import annotations

from formats.dataset import Episode, Segment
from learning.segmentation.features import FrameFeatures
from learning.segmentation.segmenter import Segmenter


class OracleSegmenter(Segmenter):
    """Reads the labels of every episode: exact segments, by definition."""

    name = "oracle"
    needs_features = False

    def segment(self, episode: Episode, features: FrameFeatures | None) -> list[Segment]:
        return list(episode.segments)
