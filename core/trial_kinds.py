"""The kinds of trial (`docs/session-files.md`): the one home of their names, of which kinds each fit
reads, and of the shortest take of each kind that the checks accept.

    static               the hand flat, still (the hand frame, the zero of every angle)
    mcp_fe               the MCP joints flexed and extended, PIP and DIP held straight
    pip_dip_fe           PIP and DIP flexed and extended, the MCP held
    thumb_mcp_ip_fe      the thumb's MCP and IP flexed and extended
    thumb_circumduction  the thumb's metacarpal circling (the CMC centre)
    abad                 the fingers spread and closed (ab-/adduction), held straight
    flexion              whole fists: every joint flexed together (the glove's calibration range)
    fist                 a tight fist held still (a held pose: repeated at every donning, it anchors a re-donning)
    grasp_cylinder       the hand closed around a cylinder (`trials[].object_mm`), held still (a second held pose)

The held poses are optional in a calibration session (the glove fit reads them like any take with markers);
the personalised model's fits do not read them (nothing there needs a held pose).
"""
from __future__ import annotations

from types import MappingProxyType

MOVEMENT_KINDS = ("static", "mcp_fe", "pip_dip_fe", "thumb_mcp_ip_fe", "thumb_circumduction", "abad", "flexion")
HELD_KINDS = ("fist", "grasp_cylinder")          # held poses the subject repeats at every donning
TRIAL_KINDS = MOVEMENT_KINDS + HELD_KINDS
EXTENDED_KINDS = ("mcp_fe", "abad")              # PIP and DIP held extended by the protocol
ZERO_KINDS = ("static",) + EXTENDED_KINDS        # PIP and DIP at their zero: the static pose and the extended kinds
FINGER_REST_KINDS = ("static", "thumb_mcp_ip_fe", "thumb_circumduction")   # the protocol leaves the fingers alone

# the kinds each fit reads
FIT_KINDS = MOVEMENT_KINDS                                            # the personalised model reads every movement
PLANE_KINDS = ("static", "mcp_fe", "pip_dip_fe", "abad", "flexion")   # the finger-plane fit
# the fingers' PIP/DIP chain (phalanx lengths, marker depths, slides) is fitted on these takes joined, the first
# required: the other takes' markers sit at other states of their slow drift, which one take's fit reads as
# geometry (docs/benchmarks.md, "The fingers' PIP/DIP chain on more takes", 2026-12-25)
CHAIN_KINDS = ("pip_dip_fe", "flexion")
COUPLING_KINDS = ("static", "mcp_fe", "abad", "flexion", "pip_dip_fe")  # the DIP-PIP coupling fit's reference angles
COUPLING_SOURCES = ("flexion", "pip_dip_fe")     # the coupling is fitted on the first of these a finger has

# the shortest take of each kind the checks accept (s): a static pose 1 s, a movement 4 s (two slow cycles)
MIN_DURATION_S = MappingProxyType({"static": 1.0, "mcp_fe": 4.0, "pip_dip_fe": 4.0, "thumb_mcp_ip_fe": 4.0,
                                   "thumb_circumduction": 4.0, "abad": 4.0, "flexion": 4.0,
                                   "fist": 2.0, "grasp_cylinder": 2.0})
# the glove-only takes of a re-donning session (`docs/redon.md`) and the shortest of each it accepts (s)
REDON_KINDS = ("static", "flexion", "abad", "thumb_circumduction") + HELD_KINDS
REDON_MIN_S = MappingProxyType({"static": 3.0, "flexion": 10.0, "abad": 8.0, "thumb_circumduction": 10.0,
                                "fist": 3.0, "grasp_cylinder": 3.0})
