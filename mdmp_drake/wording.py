"""Counts in messages, phrased as English says them: "1 seed", "2 seeds", "none verified".

Every message of the package that counts something goes through these, so that no message says
"1 seeds", "0 verified" or "violation(s)".
"""


def plural(n: int, noun: str, many: str | None = None) -> str:
    """``noun`` for n == 1, else its plural (``many``, by default ``noun`` + "s")."""
    return noun if n == 1 else (many if many is not None else noun + "s")


def counted(n: int, noun: str, many: str | None = None) -> str:
    """"1 seed", "0 seeds", "3 seeds" (``many``: an irregular plural, "vertices")."""
    return f"{n} {plural(n, noun, many)}"


def how_many(k: int, what: str, of: int | None = None) -> str:
    """k things that are ``what`` (an adjective or participle) of ``of``: "none verified",
    "none of 3 verified", "1 of 3 verified", "all 3 verified", "2 verified"."""
    if of is None:
        return f"{'none' if k == 0 else k} {what}"
    if k == 0:
        return f"none of {of} {what}"
    if k == of and of > 1:
        return f"all {of} {what}"
    return f"{k} of {of} {what}"


__all__ = ["counted", "how_many", "plural"]
