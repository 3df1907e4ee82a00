"""Progress of the steps of one photo on stderr (a tqdm bar): fitting, texture, writing.

The fit, the texture and the output files of a large photo take seconds each; the bar names
the step under way, counts the finished ones and, during the fit, shows the optimiser's stage,
step and cost (the ``Fitter``'s progress callback). ``quiet`` (the command line's ``-q``)
shows nothing. ``report(step, stage)``, where given, hears of each step and of each new stage of
the fit (the web page's dataset job), quiet or not.
"""

from __future__ import annotations

STEPS = ("fitting", "texture", "writing")


class PhotoProgress:
    """A bar over ``steps``; :meth:`step` starts the next one (finishing the one before)."""

    def __init__(self, quiet: bool, name: str = "", steps: tuple[str, ...] = STEPS, report=None):
        self._prefix = f"{name}: " if name else ""
        self._started = 0
        self._bar = None
        self._report = report
        self._step, self._stage = "", ""
        if not quiet:
            from tqdm import tqdm

            self._bar = tqdm(total=len(steps), unit="step", leave=False)

    def step(self, name: str) -> None:
        self._step, self._stage = name, ""
        if self._report is not None:
            self._report(name, "")
        if self._bar is None:
            return
        if self._started:
            self._bar.update(1)
        self._started += 1
        self._bar.set_postfix_str("")
        self._bar.set_description(f"{self._prefix}{name}")

    def fit_step(self, stage: str, step: int, cost: float) -> None:
        """The ``Fitter``'s progress callback: the stage, its step and the cost so far."""
        if self._report is not None and stage != self._stage:
            self._report(self._step, stage)
        self._stage = stage
        if self._bar is not None:
            self._bar.set_postfix_str(f"{stage} {step}: {cost:.4f}")

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> PhotoProgress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
