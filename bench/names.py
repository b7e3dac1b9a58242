"""Names the user types, checked: "did you mean" for a near miss and the accepted names, per
family where they belong to one, in one line (the CLI prints it and exits 2)."""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping


def closest(value: str, known: Iterable[str]) -> str | None:
    """The known name a typo most likely meant: difflib's closest at ratio ≥ 0.7, else one
    with the same letters in another order (``dsl`` → ``dls``), else None."""
    known = list(known)
    near = difflib.get_close_matches(value, known, n=1, cutoff=0.7)
    if near:
        return near[0]
    same = [k for k in known if len(k) == len(value) and sorted(k) == sorted(value)]
    return same[0] if same else None


def did_you_mean(value: str, known: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the closest known name, else ``";"`` (so that the
    caller's "accepted: ..." follows either way)."""
    near = closest(value, known)
    return f"; did you mean '{near}'?" if near else ";"


def unknown_message(
    what: str,
    value: str,
    known: Iterable[str] | Mapping[str, Iterable[str]],
    *,
    where: str = "",
    listing: str = "",
    limit: int = 30,
) -> str:
    """``unknown <what> '<value>'[ for <where>]; did you mean '<x>'? accepted: ...``.

    ``known`` is a list or a mapping group -> names (a family's instances, ...): a near miss
    names its group and lists that group; otherwise the groups are listed one after the
    other, a group longer than ``limit`` as its first names and a count. ``listing`` names the
    command that lists everything (said when a list is cut)."""
    groups = dict(known) if isinstance(known, Mapping) else {"": list(known)}
    groups = {g: list(v) for g, v in groups.items() if v}
    every = [n for names in groups.values() for n in names]
    near = closest(value, every)
    near = [near] if near else []
    msg = f"unknown {what} '{value}'" + (f" for {where}" if where else "")
    cut = False

    def show(names: list[str]) -> str:
        nonlocal cut
        if len(names) <= limit:
            return ", ".join(names)
        cut = True
        return ", ".join(names[:limit]) + f", … ({len(names)} in all)"

    if near:
        msg += f"; did you mean '{near[0]}'?"
        group = next(g for g, names in groups.items() if near[0] in names)
        if group and len(groups) > 1:
            msg += f" accepted ({group}): " + show(groups[group])
        else:
            msg += " accepted: " + show(groups[group])
    elif len(groups) == 1:
        msg += "; accepted: " + show(next(iter(groups.values())))
    elif groups:
        msg += "; accepted: " + "; ".join(f"({g}) {show(v)}" for g, v in groups.items())
    if cut and listing:
        msg += f" — all: {listing}"
    return msg
