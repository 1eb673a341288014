r"""Search for laser-free TDI combinations over virtual photon paths (``tqpipe tdi search``).

Modules, bottom up: :mod:`.walks` (signed walks, path strings, symmetries, enumeration),
:mod:`.algebra` (commuting forms, exact laser content, exact shift matches),
:mod:`.classify` (symmetric-arm and equal-arm classes), :mod:`.residuals` (first-order laser
residual relative to X1 on analytic reference delays), :mod:`.names` (short catalogue names),
:mod:`.find` (the search), :mod:`.write` (catalogue file), :mod:`.cli` (command line).
"""

from .algebra import Laurent, commuting_key, commuting_laser_content, commuting_polynomials, exact_shift_match
from .classify import X1_PATH, classify, equal_arm_kind, symmetric_factor, symmetric_polynomials
from .cli import build_parser, format_summary, main
from .find import KNOWN, Found, SearchResult, search
from .names import assign_names, class_letter, sequence_letters
from .residuals import ResidualMeter, ResidualSetup, measure_residuals, reference_delays
from .walks import (HOPS, RELABELS, SC, Hop, Walk, canonical_codes, decode, enumerate_walks, hop_link, hop_operator, is_closed, is_laser_free_commuting, is_retrace, link_balance, parse_path, path_string, relabel_walk, reverse_walk, rotate_walk, total_chain, walk_classes, walk_combination)
from .write import write_catalogue

__all__ = [
    "Hop", "Walk", "Laurent", "HOPS", "RELABELS", "SC", "KNOWN", "X1_PATH",
    "hop_operator", "hop_link", "is_retrace", "link_balance", "is_closed", "is_laser_free_commuting",
    "total_chain", "path_string", "parse_path", "walk_combination", "relabel_walk", "reverse_walk",
    "rotate_walk", "enumerate_walks", "canonical_codes", "decode", "walk_classes",
    "commuting_polynomials", "commuting_laser_content", "commuting_key", "exact_shift_match",
    "symmetric_polynomials", "classify", "equal_arm_kind", "symmetric_factor",
    "ResidualSetup", "ResidualMeter", "measure_residuals", "reference_delays",
    "class_letter", "sequence_letters", "assign_names",
    "Found", "SearchResult", "search", "write_catalogue", "build_parser", "main", "format_summary",
]
