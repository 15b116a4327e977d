"""What the glove's validation figures are against, in one place: the validator the verdict judges by
(`validated_against`), where its figures and the reference's are shown (`shown_in`), and what each place says
about it, built from those: the CLI's line (`validated_line`), the report's sentence (`validated_sentence`),
Review's few words (`validated_words`, and `validated_short` for its verdict label). The validators' names are
the vocabulary's (`calibration.vocabulary.method_name`, short; `calibration.vocabulary.validator_words`, long).
"""
from __future__ import annotations

from handcal.calibration.angles.methods import REFERENCE
from handcal.calibration.vocabulary import method_name, validator_words

VERDICT = "the verdict"
VALIDATORS_TABLE = "the validation table"           # the figures against every validator, side by side
FILE_FIGURES = ("Table 4", "calibration.json")      # always against the reference angles, as the paper's


def validated_against(result) -> str:
    """The validator the verdict judges by: the result's `validated_against` when it holds figures for it,
    else "reference" (the calibration file's `validation`)."""
    v = result.validated_against
    return v if result.validation.get(v) else REFERENCE


def shown_in(by: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(where the figures against validator `by` are shown, where the reference's are beside them: () when `by`
    is the reference)."""
    if by == REFERENCE:
        return (VERDICT, *FILE_FIGURES), ()
    return (VERDICT, VALIDATORS_TABLE), FILE_FIGURES


def _listed(words) -> str:
    """'a', 'a and b', 'a, b and c'."""
    words = list(words)
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def validated_line(by: str) -> str:
    """The CLI's line: 'validation: the verdict judges the glove against the best angles (the validation table
    above); Table 4 and calibration.json: against the reference angles'."""
    own, beside = shown_in(by)
    places = [p for p in own if p != VERDICT]
    line = f"validation: {VERDICT} judges the glove against the {method_name(by)}"
    if not beside:
        return f"{line} ({', '.join(places)})"
    return f"{line} ({_listed(places)} above); {_listed(beside)}: against the {method_name(REFERENCE)}"


def validated_sentence(by: str) -> str:
    """The report's sentence: 'Validated against <validator_words(by)>: the verdict and the validation table;
    against <the reference's words> beside it: Table 4 and calibration.json.'"""
    own, beside = shown_in(by)
    text = f"Validated against {validator_words(by)}: {_listed(own)}"
    if beside:
        text += f"; against {validator_words(REFERENCE)} beside it: {_listed(beside)}"
    return text + "."


def validated_words(by: str) -> str:
    """Review's words: 'Validated against the best angles the session supports (...).'"""
    return f"Validated against {validator_words(by)}."


def validated_short(by: str) -> str:
    """A few words for a label: 'validated against the best angles'."""
    return f"validated against the {method_name(by)}"
