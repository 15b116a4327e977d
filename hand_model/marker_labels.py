"""Marker labels per digit (`docs/markers.md`): the one home of these names.

    DORSUM_LABELS   CAP, MCP2-MCP5: rigid with the back of the hand (they carry the hand frame)
    FINGER_LABELS   {finger: (MCPk, PIPk, DIPk, TIPk)}: the joint markers of each finger, proximal first
    THUMB_LABELS    (CMC1, MCP1, IP1, TIP1)
    FINGER_CHAIN    {finger: (PIPk, DIPk, TIPk)}: the markers on a finger's phalanges
    THUMB_CHAIN     (MCP1, IP1, TIP1): the markers on the thumb's phalanges (what the thumb IK solves from)
    DIP_LABELS      {finger: DIPk}: the one marker per finger of the reduced (IK) set
    SPEC_LABELS     the full set of 21 labels, in the order of `docs/markers.md`
    DIGIT_LABELS    the finger labels (finger by finger, proximal first), then the thumb's
    REDUCED_LABELS  the reduced set: the dorsum, one DIP marker per finger, the thumb chain
"""
from __future__ import annotations

from handcal.hand_model.digits import FINGER_NUMBER, FINGERS

DORSUM_LABELS = ("CAP",) + tuple(f"MCP{n}" for n in FINGER_NUMBER.values())
FINGER_LABELS = {f: (f"MCP{n}", f"PIP{n}", f"DIP{n}", f"TIP{n}") for f, n in FINGER_NUMBER.items()}
THUMB_LABELS = ("CMC1", "MCP1", "IP1", "TIP1")
FINGER_CHAIN = {f: labels[1:] for f, labels in FINGER_LABELS.items()}
THUMB_CHAIN = THUMB_LABELS[1:]
DIP_LABELS = {f: FINGER_LABELS[f][2] for f in FINGERS}
SPEC_LABELS = (("CAP",) + tuple(FINGER_LABELS[f][j] for j in range(4) for f in FINGERS) + THUMB_LABELS)
DIGIT_LABELS = tuple(lab for f in FINGERS for lab in FINGER_LABELS[f]) + THUMB_LABELS
REDUCED_LABELS = DORSUM_LABELS + tuple(DIP_LABELS.values()) + THUMB_CHAIN
