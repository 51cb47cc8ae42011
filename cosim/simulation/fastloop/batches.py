"""The exchange at one time as a few array calls instead of two FMI calls per link.

Execution.exchange moves values link by link in dependency order: an output with direct
feedthrough is read only after the inputs it depends on are set.  The same values result
from any order that keeps that rule, since an output does not change with an input it does
not depend on.  So links are put on levels (a link's level is one more than the highest
level of the links into the feedthrough inputs of its source), and each level becomes one
get call per source and one set call per destination.  Rates follow the same levels, as an
output derivative depends on the rates of the same feedthrough inputs.  The Ecos-like
simultaneous exchange reads every value before writing any: its values are all on one level.

Fewer calls each carrying several values cost the FMU less too: its state and argument
checks run once per call and its outputs are computed once per batch of inputs."""

from __future__ import annotations

from dataclasses import dataclass

READ, WRITE, READ_RATES, WRITE_RATES = 0, 1, 2, 3


@dataclass
class Batch:
    kind: int
    slave: str
    links: list[int]  # indices into the exchange order
    vrs: list[int]    # the value reference of each on ``slave``


def levels(order, simultaneous: bool = False) -> list[int]:
    """The level of each link of ``order`` (which already has sources before the links they feed)."""
    if simultaneous:
        return [0] * len(order)
    feeding = {(l.dst.name, l.dst_name): k for k, l in enumerate(order)}
    level = [0] * len(order)
    for k, link in enumerate(order):
        ups = [feeding[(link.src.name, u)] for u in link.src.feedthrough.get(link.src_name, ())
               if (link.src.name, u) in feeding]
        level[k] = 1 + max(level[j] for j in ups) if ups else 0
    return level


def _grouped(kind, ks, order, by_source):
    groups: dict[str, Batch] = {}
    for k in ks:
        link = order[k]
        slave, vr = (link.src.name, link.src_vr) if by_source else (link.dst.name, link.dst_vr)
        groups.setdefault(slave, Batch(kind, slave, [], [])).links.append(k)
        groups[slave].vrs.append(vr)
    return list(groups.values())


def unobserved(order, candidates) -> set[int]:
    """The links among ``candidates`` whose exchanged rate nothing reads before the algorithm
    replaces it: a rate is seen only through the output derivatives of its destination's
    outputs that depend on that input, and those are read only for links that are not
    skipped themselves."""
    skip = set(candidates)
    while True:
        seen = set()
        for j, link in enumerate(order):
            if j in skip:
                continue
            for u in link.src.feedthrough.get(link.src_name, ()):
                seen.add((link.src.name, u))
        observed = {k for k in skip if (order[k].dst.name, order[k].dst_name) in seen}
        if not observed:
            return skip
        skip -= observed


def exchange_batches(order, extrapolate: bool, simultaneous: bool = False, replaced_rates=()) -> list[Batch]:
    """The batches of one exchange: every level's reads then its writes, then, when
    extrapolating, the rates the same way (only into slaves that take them).

    ``replaced_rates``: links whose rate the algorithm sets again before the destination steps
    (Gauss-Seidel interpolates from a source already stepped); those nothing reads before are
    left out, which moves nothing an FMU computes with."""
    skip = unobserved(order, replaced_rates) if extrapolate else set()
    level = levels(order, simultaneous)
    batches = []
    for lv in range(max(level, default=-1) + 1):
        ks = [k for k in range(len(order)) if level[k] == lv]
        batches += _grouped(READ, ks, order, True) + _grouped(WRITE, ks, order, False)
    if extrapolate:
        # rates move link by link in dependency order in either exchange
        level = levels(order)
        for lv in range(max(level, default=-1) + 1):
            ks = [k for k in range(len(order)) if level[k] == lv and order[k].dst.can_interpolate and k not in skip]
            # a source without output derivatives passes rate 0: nothing to read
            reads = [k for k in ks if order[k].src.output_derivatives]
            batches += _grouped(READ_RATES, reads, order, True) + _grouped(WRITE_RATES, ks, order, False)
    return batches
