"""The three papers' published numbers that ``tlfd reproduce`` sets beside its own, each cited.

Values are fractions (0.9748 is 97.48%). ``PUBLISHED`` maps a figure's id (the id of the figure in
``results.json``) to the paper, the table or figure and the value it prints; the papers are in
``../shared/papers/`` (see its README), and issues 11 to 14 quote the same numbers in their tables.
"""

from __future__ import annotations

from typing import Any

TRLFD = "TR-LfD (Carpio et al.)"
DRQN = "DRQN (Clark-Turner and Begum)"
MSS = "MSS (hierarchical multi-step tasks from video)"

# TR-LfD's Table I ("Accuracy on automated interventions"), rows by (gaze, gesture, speech):
# the TR-LfD and DR-LfD columns.
_TABLE_I = {
    (False, False, False): (0.944, 0.958),
    (False, False, True): (1.0, 0.75),
    (False, True, False): (0.917, 0.25),
    (False, True, True): (0.833, 0.688),
    (True, False, False): (0.944, 0.875),
    (True, False, True): (0.917, 0.813),
    (True, True, False): (1.0, 0.063),
    (True, True, True): (1.0, 0.375),
}


def response_id(gaze: bool, gesture: bool, speech: bool) -> str:
    """The id part of a Table I row: the modalities of the response, or ``none``."""
    names = [name for name, on in (("gaze", gaze), ("gesture", gesture), ("speech", speech)) if on]
    return "+".join(names) or "none"


def _published() -> dict[str, dict[str, Any]]:
    table: dict[str, dict[str, Any]] = {
        "trlfd.windows.fused": {"paper": TRLFD, "figure": "Fig. 8: window accuracy of the SRL classifiers",
                                "published": 0.92, "bound": "over", "source": "section VI-A, Fig. 8 (over 92%)"},
        "trlfd.windows.audio.HUMAN": {"paper": TRLFD, "figure": "Fig. 8: the audio CNN's HUMAN class",
                                      "published": 0.8372, "source": "section VI-A (83.72%)"},
        "trlfd.vi_a.session": {"paper": TRLFD, "figure": "VI-A: session accuracy, evaluation set",
                               "published": 0.9748, "source": "section VI-A (97.48%, 2 of 50 failed)"},
        "trlfd.vi_b.closed_loop": {"paper": TRLFD, "figure": "VI-B: automated interventions, unseen participants",
                                   "published": 0.8426, "source": "section VI-B (84.26%, 91 of 108)"},
        "trlfd.table_i.trlfd.all": {"paper": TRLFD, "figure": "Table I: TR-LfD, total", "published": 0.944,
                                    "source": "Table I"},
        "trlfd.table_i.drlfd.all": {"paper": TRLFD, "figure": "Table I: DR-LfD, total", "published": 0.678,
                                    "source": "Table I"},
        "drqn.loo.mean": {"paper": DRQN, "figure": "Fig. 5: leave-one-out accuracy, mean", "published": 0.628,
                          "source": "section V (62.8%)"},
        "drqn.loo.random": {"paper": DRQN, "figure": "random policy on the same decisions", "published": 0.433,
                            "source": "section V (43.3%)"},
        "drqn.loo.best": {"paper": DRQN, "figure": "Fig. 5: best fold", "published": 0.833,
                          "source": "section V (83.3%, participant 7)"},
        "drqn.loo.worst": {"paper": DRQN, "figure": "Fig. 5: worst fold", "published": 0.432,
                           "source": "section V (43.2%, participant 8)"},
        "mss.gti.maxent": {"paper": MSS, "figure": "comparison with GTI: the proposed policy", "published": 1.0,
                           "source": "section IV-C 4 (100.0%)"},
        "mss.gti.gti": {"paper": MSS, "figure": "comparison with GTI: GTI", "published": 0.65,
                        "source": "section IV-C 4 (65.0%)"},
        "mss.fig4b.temporal.15": {"paper": MSS, "figure": "Fig. 4b: 30 temporal features, 15 demonstrations",
                                  "published": 1.0, "source": "section IV-C 1 (100% from 15 demonstrations)"},
        "mss.fig4b.spatial.30": {"paper": MSS, "figure": "Fig. 4b: 30 spatial features, 30 demonstrations",
                                 "published": 1.0, "source": "section IV-C 1 (100% needs 30 demonstrations)"},
        "mss.fig5.maxent.15": {"paper": MSS, "figure": "Fig. 5: max-entropy policy, 15 demonstrations",
                               "published": 1.0, "source": "section IV-C 2 (100% from 15 samples)"},
        # Ours at its largest count, every training demonstration (the paper: all 48 samples).
        "mss.fig5.bc.all": {"paper": MSS, "figure": "Fig. 5: behaviour cloning, every demonstration", "published": 1.0,
                            "source": "section IV-C 2 (BC needs all 48 samples for 100%)"},
    }
    for loss, value in zip(("0%", "10%", "20%", "30%", "40%"), (1.0, 1.0, 0.92, 0.75, 0.75)):
        table[f"mss.table_i.{loss}"] = {"paper": MSS, "figure": f"Table I: {loss} of each segment's frames lost",
                                        "published": value, "source": "Table I (Robustness)"}
    for (gaze, gesture, speech), (trlfd, drlfd) in _TABLE_I.items():
        row = response_id(gaze, gesture, speech)
        table[f"trlfd.table_i.trlfd.{row}"] = {"paper": TRLFD, "figure": f"Table I: TR-LfD, response {row}",
                                               "published": trlfd, "source": "Table I"}
        table[f"trlfd.table_i.drlfd.{row}"] = {"paper": TRLFD, "figure": f"Table I: DR-LfD, response {row}",
                                               "published": drlfd, "source": "Table I"}
    return table


PUBLISHED: dict[str, dict[str, Any]] = _published()
