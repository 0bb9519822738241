"""Tables that set the paper's closed forms against the BEM, and ``report.md``.

A :class:`Table` holds one case: for each parameter point the printed form,
ERRATA's corrected form, the reduced model of ``validation/<case>.py`` and
the BEM value of the same quantity.  Every difference is relative to the BEM
(``|form - BEM| / |BEM|``, or ``/ scale`` when the expected value is 0).

Verdict rule (:func:`form_verdict`), stated in every report:

* a form agrees at a point if its difference is at most ``tolerance``
  (the BEM's own error: for eps sweeps the change of the BEM value at the
  largest eps from one icosphere level coarser; otherwise a bound stated
  under the table);
* over an eps sweep, a form that does not agree everywhere is *confirmed to
  leading order* if its difference shrinks as eps -> 0 at an observed rate of
  at least ``expected_order - RATE_SLACK`` between the two smallest eps; it
  *disagrees* otherwise.  The observed rate between consecutive eps is
  ``ln(d_i / d_j) / ln(eps_i / eps_j)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from bem.atomic import atomic_path

FORMS = ("printed", "corrected", "reduced")
FORM_LABELS = {"printed": "printed", "corrected": "corrected", "reduced": "reduced model"}

RATE_SLACK = 0.5
"""Allowed shortfall of the observed rate: with eps a factor 2 apart, a next-order
term of relative size up to ~40 % of the leading remainder shifts a two-point rate
by less than log2(1.4) = 0.5."""


def relative_difference(value: float, reference: float) -> float:
    """``value / reference - 1`` (signed); ``value - reference`` when the reference is 0."""
    return (value - reference) / reference if reference != 0.0 else value - reference


def truncation_sentence(order: float, epss: list[float]) -> str:
    """What the corrected closed form's own truncation is over an eps sweep, in one sentence:
    its relative remainder is ``O(eps^order)``, of size ``eps^order`` at each end (the coefficient is
    the form's unknown next term)."""
    big, small = max(epss), min(epss)
    size = (f"{big ** order:.2g} at eps = {big:g}" if big == small else
            f"{big ** order:.2g} at eps = {big:g} to {small ** order:.2g} at eps = {small:g}")
    return (f"the corrected form is truncated: its own relative error is O(eps^{order:g}) = {size}, times a "
            "coefficient it does not give; a difference of that order is the form's, not the BEM's")


@dataclass(frozen=True)
class Row:
    """One parameter point of a case.

    parameter : human-readable point, e.g. ``"eps=0.05"``.
    eps : the expansion parameter (None for single-point tables).
    bem : the BEM value of the table's quantity.
    printed, corrected, reduced : the same quantity from the paper's closed form,
        ERRATA's form and the reduced model (None where there is none).
    detail : what the BEM run was (elements, samples, seconds).
    """

    parameter: str
    eps: float | None
    bem: float
    printed: float | None = None
    corrected: float | None = None
    reduced: float | None = None
    detail: str = ""

    def value(self, form: str) -> float | None:
        if form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {form!r}")
        return getattr(self, form)


@dataclass(frozen=True)
class Table:
    """One validation case.

    name : case id (``two-spheres``); title : heading; quantity : what the numbers are.
    rows : the parameter points (eps sweeps in any order).
    tolerance : relative agreement allowed at a point (BEM discretisation error).
    expected_order : order in eps of ``(corrected - BEM) / BEM`` (None: no eps sweep).
    scale : divide differences by this instead of ``|BEM|`` (expected value 0).
    notes : sentences printed under the table (what was run, references, caveats).
    """

    name: str
    title: str
    quantity: str
    rows: tuple[Row, ...]
    tolerance: float
    expected_order: float | None = None
    scale: float | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if not self.rows:
            raise ValueError(f"table {self.name!r} has no rows")
        if not self.tolerance >= 0:
            raise ValueError(f"table {self.name!r}: tolerance must be >= 0, got {self.tolerance}")
        if self.expected_order is not None and any(r.eps is None or r.eps <= 0 for r in self.rows):
            raise ValueError(f"table {self.name!r}: an eps sweep needs eps > 0 on every row")

    def forms(self) -> tuple[str, ...]:
        """The forms present on at least one row."""
        return tuple(f for f in FORMS if any(r.value(f) is not None for r in self.rows))

    def difference(self, row: Row, form: str) -> float | None:
        """``|form - BEM| / |BEM|`` (or ``/ scale``); None if the row has no such form."""
        value = row.value(form)
        if value is None:
            return None
        if self.scale is not None:
            return abs(value - row.bem) / self.scale
        return abs(relative_difference(value, row.bem))

    def sweep(self, form: str) -> list[tuple[float, float]]:
        """(eps, difference) of ``form`` by decreasing eps."""
        pairs = [(r.eps, self.difference(r, form)) for r in self.rows if r.value(form) is not None]
        return sorted(pairs, key=lambda p: -p[0])

    def truncation(self) -> str | None:
        """The corrected form's own truncation over the sweep (:func:`truncation_sentence`); None
        without an eps sweep."""
        if self.expected_order is None:
            return None
        return truncation_sentence(self.expected_order, [r.eps for r in self.rows])

    def rates(self, form: str) -> list[float]:
        """Observed rates of the difference between consecutive eps (decreasing eps)."""
        return observed_rates(self.sweep(form))


def observed_rates(sweep: list[tuple[float, float]]) -> list[float]:
    """``ln(d_i / d_{i+1}) / ln(eps_i / eps_{i+1})`` for (eps, d) pairs by decreasing eps;
    ``nan`` where a difference is 0 (no rate to measure)."""
    out = []
    for (e1, d1), (e2, d2) in zip(sweep[:-1], sweep[1:]):
        out.append(math.log(d1 / d2) / math.log(e1 / e2) if d1 > 0 and d2 > 0 else math.nan)
    return out


def form_verdict(table: Table, form: str) -> tuple[bool, str]:
    """Does ``form`` agree with the BEM (module docstring rule)?  (agrees, sentence)."""
    label = FORM_LABELS[form]
    rows = [r for r in table.rows if r.value(form) is not None]
    diffs = [table.difference(r, form) for r in rows]
    worst = max(diffs)
    if worst <= table.tolerance:
        return True, f"{label}: agrees with the BEM within {table.tolerance:.2g} at every point (worst {worst:.2e})."
    if table.expected_order is None or len(rows) < 2:
        where = rows[diffs.index(worst)].parameter
        return False, (f"{label}: DISAGREES with the BEM: difference {worst:.3g} at {where} "
                       f"exceeds the tolerance {table.tolerance:.2g}.")
    sweep = table.sweep(form)
    rate = table.rates(form)[-1]
    eps_min, d_min = sweep[-1]
    needed = table.expected_order - RATE_SLACK
    if d_min <= table.tolerance or (math.isfinite(rate) and rate >= needed):
        return True, (f"{label}: approaches the BEM as eps -> 0 at observed rate {rate:.2f} "
                      f"(expected {table.expected_order:g}); difference {d_min:.3g} at eps = {eps_min:g}.")
    return False, (f"{label}: DISAGREES with the BEM: difference {d_min:.3g} at eps = {eps_min:g} and "
                   f"observed rate {rate:.2f} < {needed:g} (expected {table.expected_order:g}).")


def verdicts(table: Table) -> list[tuple[bool, str]]:
    """:func:`form_verdict` for every form present in the table."""
    return [form_verdict(table, f) for f in table.forms()]


def _number(x: float | None) -> str:
    return "" if x is None else f"{x:.6g}"


def markdown(table: Table) -> str:
    """The table, its observed rates and verdicts as Markdown."""
    forms = table.forms()
    head = ["parameter", *(FORM_LABELS[f] for f in forms), "BEM",
            *(f"diff {FORM_LABELS[f]}" for f in forms), "BEM run"]
    lines = [f"### {table.title}", "", f"Quantity: {table.quantity}. Differences: |form - BEM| / "
             + ("|BEM|" if table.scale is None else f"{table.scale:.4g}") + ".", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in table.rows:
        diffs = [table.difference(r, f) for f in forms]
        cells = [r.parameter, *(_number(r.value(f)) for f in forms), _number(r.bem),
                 *("" if d is None else f"{d:.3g}" for d in diffs), r.detail]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    if table.expected_order is not None:
        lines.append(f"- {table.truncation()}")
        for f in forms:
            rates = ", ".join(f"{x:.2f}" for x in table.rates(f))
            lines.append(f"- observed rate of the {FORM_LABELS[f]} difference with eps: {rates or 'n/a'}")
    for ok, sentence in verdicts(table):
        lines.append(f"- {'OK' if ok else '**DISAGREEMENT**'}: {sentence}")
    lines += [f"- {n}" for n in table.notes]
    return "\n".join(lines) + "\n"


def write_report(out_dir: str | Path, tables: list[Table], figures: list[Path],
                 header: str) -> Path:
    """Write ``out_dir/report.md``: ``header``, the rule, every table, the figures
    (linked relative to ``out_dir``).  Returns the path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rule = __doc__.split("Verdict rule", 1)[1].split('"""')[0].strip()
    parts = ["# Validation against the paper", "", header, "", "Verdict rule " + rule, ""]
    parts += [markdown(t) for t in tables]
    if figures:
        parts += ["## Figures", ""]
        parts += [f"![{p.stem}]({Path(p).resolve().relative_to(out.resolve())})\n" for p in figures]
    path = out / "report.md"
    with atomic_path(path) as temporary:  # whole or not at all; a full device's error names the report
        temporary.write_text("\n".join(parts))
    return path
