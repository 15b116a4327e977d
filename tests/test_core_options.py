"""handcal.core.options: one check and one wording for "one of these choices"."""
import pytest

from handcal.core.errors import InputError
from handcal.core.options import check_choice, expected_one_of


def test_check_choice():
    assert check_choice("cm", ("mm", "cm")) == "cm"
    assert check_choice(None, ("mm",), "units", optional=True) is None
    with pytest.raises(InputError, match=r"^tracker.units: 'in' \(expected one of mm, cm\)$"):
        check_choice("in", ("mm", "cm"), "tracker.units")
    with pytest.raises(InputError, match=r"^t.kind: unknown trial kind 'x' \(expected one of a, b\)$"):
        check_choice("x", {"a": 1, "b": 2}, "t.kind", what="unknown trial kind ")
    with pytest.raises(ValueError, match=r"^sound 'x' \(expected one of a\)$") as exc:
        check_choice("x", ("a",), what="sound ")
    assert type(exc.value) is ValueError          # a caller's bad argument, not bad input
    with pytest.raises(InputError, match=r"^u: None \(expected one of a\)$"):
        check_choice(None, ("a",), "u")
    assert expected_one_of(3, ["a", "b"], shown="3.0") == "3.0 (expected one of a, b)"
