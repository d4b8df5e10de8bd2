"""Horizontal links: the strength rho* = u_h/u_s the links between neighbouring masses need
so that a steady state survives them (``strength``), and its compiled window loops
(``kernels``)."""

from atlas.links.strength import (
    LinkCriterionNotImplemented,
    LinkHistory,
    add_link_strength_needed,
    history_from_rows,
    link_demand,
    link_history,
    link_strength_needed,
    link_strength_needed_from_rows,
)

__all__ = [
    "LinkCriterionNotImplemented",
    "LinkHistory",
    "add_link_strength_needed",
    "history_from_rows",
    "link_demand",
    "link_history",
    "link_strength_needed",
    "link_strength_needed_from_rows",
]
