"""The outputs `gpmform plan` draws into a plan folder, as `gpmform.Plan.write` takes them."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from gpmform.planfolder import Output, Plan

__all__ = ["plan_outputs"]


def plan_outputs(
    *, figures: bool = True, report: bool = True, progress: Callable[[str], None] | None = None
) -> list[Output]:
    """The figures and ``report.html`` as outputs for ``plan.write(out, outputs=...)``.

    Example
    -------
    >>> result = gpmform.plan("seed")                                # doctest: +SKIP
    >>> result.write("seed-out", outputs=plan_outputs())             # doctest: +SKIP
    """
    say = progress or (lambda msg: None)
    out: list[Output] = []
    if figures:

        def draw_figures(plan: Plan, d: Path):
            from .figures import start_figures

            say("drawing the figures")
            return start_figures(plan, d)  # in worker processes, while the rest is written

        def draw_power(plan: Plan, d: Path) -> list[Path]:
            from .energy import write_power_figure

            return write_power_figure(plan, d)  # here, while the workers draw the rest

        out.extend([draw_figures, draw_power])
    if report:

        def draw_report(plan: Plan, d: Path) -> list[Path]:
            from .html import write_report

            say("writing report.html")
            return [write_report(plan, d / "report.html")]

        out.append(draw_report)
    return out
