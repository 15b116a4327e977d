"""Plain words for the operator: code names in a message replaced, file names left as they are."""
from handcal.calibration.vocabulary import plain_words


def test_plain_words_replaces_code_names_but_not_file_names():
    assert plain_words("flexion.c3d: index_dip_fe: NaN in 1.0 s: TIP2 missing") == \
        "flexion.c3d: Index DIP: NaN in 1.0 s: TIP2 missing"
    assert plain_words("thumb_circumduction: reference: index_mcp_abad, middle_ring_abad") == \
        "Thumb: circles at the base (CMC): reference: Index MCP ab-ad, Middle\u2013ring spread"
    assert plain_words("flexion_v1: thumb_near at its limit.") == \
        "Open and close the hand (validation 1): Thumb CMC sensor at its limit."
    assert plain_words("mcp_fe_2 was too short") == "Knuckle bending (MCP), take 2 was too short"
    assert plain_words("static_end: glove drift") == "Static pose again (end of the session): glove drift"
    assert plain_words("static_end_2") == "Static pose again (end of the session), take 2"


def test_take_names_in_full_and_as_the_step_list_has_them():
    from handcal.calibration.vocabulary import take_name
    assert take_name("abad") == "Spread the fingers (ab-ad)" and take_name("abad", short=True) == "Spread fingers"
    assert take_name("mcp_fe_2", short=True) == "Knuckles (MCP), take 2"
    assert take_name("static_end", short=True) == "Static (end)"
    assert take_name("flexion_v1") == "Open and close the hand (validation 1)" and take_name("odd") == "odd"
    for kept in ("/data/S01/mcp_fe.c3d", "flexion_v1.glove.csv", "C:\\lab\\pip_dip_fe.tsv", "CAP, MCP2 missing",
                 "an unknown_code stays"):
        assert plain_words(kept) == kept


def test_plain_words_names_a_one_word_take_where_a_message_starts():
    assert plain_words("static, reference angles: index_mcp_fe: NaN in 2.0 s; abad, IK angles: x") == \
        "Static pose, reference angles: Index MCP: NaN in 2.0 s; Spread the fingers (ab-ad), IK angles: x"
    for kept in ("the static pose is flat", "static.c3d: labels", "flexion of the thumb"):
        assert plain_words(kept) == kept


def test_the_glove_zero_words_say_which_sensors_took_the_glove_s_counts_whole():
    """Under the weighted zero a digit group calibrated against other angles than the reference has no measured
    zero error to weigh (its sensors take the glove's counts in the static takes whole): the words say so per group."""
    from handcal.calibration.vocabulary import GLOVE_ZERO_WORDS, glove_zero_words

    reference = {"fingers": "reference", "thumb": "reference"}
    assert glove_zero_words("weighted", option=False, calibrated_against=reference) == GLOVE_ZERO_WORDS["weighted"]
    words = glove_zero_words("weighted", calibrated_against={"fingers": "best", "thumb": "reference"})
    assert words == ("the finger sensors (calibrated against the best angles, whose zero's error the session does "
                     "not measure): the glove's own counts in the static takes; the thumb sensors: a weighted mean of "
                     "the glove's own counts in the static takes and the target angles' zero, each weighted by how "
                     "well the session measures it; the finger spread sensors keep the target's "
                     "(--glove-zero weighted)")
    assert glove_zero_words("static", calibrated_against={"fingers": "best"}) == \
        f"{GLOVE_ZERO_WORDS['static']} (--glove-zero static)"
