"""The angle methods and marker sets: the one home of their names.

    reference  angles from every marker of a digit and the centres of rotation (the full marker set)
    best       the reference method's chains refitted over each take with every marker's slow drift and the
               subject's DIP-PIP coupling (`handcal.calibration.angles.best_angles`; the reference marker set)
    ik         angles by inverse kinematics of the personalised model from the reduced set (one DIP
               marker per finger, the thumb's chain)
    live       what the wizard's live plot shows: either of the two, computed block by block as the
               frames arrive, on the geometry of the takes recorded before (`handcal.calibration.live.live_angles`)

The glove may also be calibrated against `reference+best` (`REFERENCE_BEST`): per sample the mean of the two
methods' angles (they differ only where best refits: the fingers' MCP f-e, PIP and DIP, the thumb's IP;
`docs/glove-calibration.md`).

A marker set is named after the method it serves: "reference" (`SPEC_LABELS`) or "ik" (`REDUCED_LABELS`,
`handcal.hand_model.marker_labels`). The glove's sensors are calibrated against one offline method per digit group.
"""
from __future__ import annotations

REFERENCE, IK, LIVE, BEST = "reference", "ik", "live", "best"
METHODS = (REFERENCE, IK)                  # the offline methods with a marker set of their own
CALIBRATION_METHODS = (REFERENCE, IK, BEST)   # what `process` calibrates against (best: the reference set)
REFERENCE_BEST = "reference+best"          # the mean of the two, a calibration target only (not an angle method)
CALIBRATION_TARGETS = CALIBRATION_METHODS + (REFERENCE_BEST,)   # what `process --fingers/--thumb` accepts
VALIDATION_METHODS = (BEST, REFERENCE)     # what `process` validates the glove against (the verdict's first)
GLOVE_COUPLING_SOURCES = (REFERENCE_BEST, REFERENCE)   # what the glove's DIP coupling is fitted on (default first)
STATIC, TARGET, WEIGHTED = "static", "target", "weighted"
# where the glove sensors' curves take their zero from (default first): between the glove's counts in the static
# takes and the level their target angles give them, by the uncertainties the session measures of each
# (`glove.fit.pin_weight`); the static takes' counts alone (`glove.fit.pinned_to_zero`); the target's level alone
GLOVE_ZERO_SOURCES = (WEIGHTED, STATIC, TARGET)
ANGLE_METHODS = (REFERENCE, IK, BEST, LIVE)   # what `handcal angles --method` computes
MARKER_SETS = (REFERENCE, IK)              # the full and the reduced marker set
GROUPS = ("fingers", "thumb")              # the digit groups each calibrated against one method
