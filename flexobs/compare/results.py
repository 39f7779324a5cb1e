"""The comparison's results: its rows and the table, CSV, JSON and plot made from them."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._json import _jsonable
from .cases import SAMPLE_RATE, TUNING_AMPLITUDE

__all__ = ["ComparisonRow", "Comparison"]


@dataclass
class ComparisonRow:
    """One estimator on one setting of one case.

    Attributes
    ----------
    case, setting, estimator : str
    parameter : str
        Its setting in words (tuned value, default, gains preset).
    options : dict
        The options it was built with.
    link_rms, link_peak, motor_rms, motor_peak : float
        Velocity errors after ``skip`` [rad/s]; NaN if it diverged.
    link_rms_per_joint, motor_rms_per_joint : list of float
        Per joint [rad/s].
    us_per_sample : float
        Median time per ``update`` call [µs].
    aba_us : float
        Time of one bare ``pin.aba`` call on the case's robot, timed just before the estimator
        [µs].
    diverged : str or None
        The error message when the estimator diverged.
    tuning : dict or None
        :meth:`flexobs.compare.Tuning.describe` of its grid search.
    estimate_file : str or None
        Its estimate CSV, relative to the output folder.
    """

    case: str
    setting: str
    estimator: str
    parameter: str
    options: dict
    link_rms: float
    link_peak: float
    motor_rms: float
    motor_peak: float
    link_rms_per_joint: list
    motor_rms_per_joint: list
    us_per_sample: float
    aba_us: float
    diverged: str | None = None
    tuning: dict | None = None
    estimate_file: str | None = None

    @property
    def aba_ratio(self) -> float:
        """Cost per sample in bare ABA calls."""
        return self.us_per_sample / self.aba_us

    def describe(self) -> dict:
        """A JSON-serialisable description, with ``aba_ratio``."""
        values = dataclasses.asdict(self)
        values["aba_ratio"] = self.aba_ratio
        return _jsonable(values)


_CSV_COLUMNS = (
    "case", "setting", "estimator", "parameter", "link_rms", "link_peak", "motor_rms",
    "motor_peak", "us_per_sample", "aba_us", "aba_ratio", "diverged",
)  # fmt: skip


@dataclass
class Comparison:
    """The comparison's results: one :class:`ComparisonRow` per (case, setting, estimator).

    Attributes
    ----------
    rows : list of ComparisonRow
    cases : dict
        Per case: title, robot, gear ratios, reference amplitudes, ``aba_us``, recording times.
    settings : dict
        Per setting: description, sensors (:meth:`flexobs.Sensors.describe` per case) and
        plant error.
    options : dict
        duration, skip, seed, tune, grids, estimators, timing passes.
    environment : dict
        Versions and BLAS threads setting, for the cost figures.
    """

    rows: list = field(default_factory=list)
    cases: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)
    environment: dict = field(default_factory=dict)

    def table(self) -> str:
        """The results as a Markdown table (the best RMS of each group in bold)."""
        skip = self.options.get("skip", 0.5)
        tuned = self.options.get("tune", True)
        lines = [
            f"Velocity errors [rad/s] after the first {skip:g} s, over all joints (RMS over "
            "joints and samples; peak = max |error|); cost in µs per update and in bare "
            "`pin.aba` calls. "
            + ("Baselines tuned by grid search on a separate tuning run (reference amplitude "
               f"x{TUNING_AMPLITUDE:g}, other noise seed); the observer keeps the robot's "
               "default gains." if tuned else "Every estimator at its defaults (not tuned).")
            + f" Sample rate {SAMPLE_RATE:g} Hz.",
            "",
            "| case | sensors | estimator | parameters | link RMS | link peak | motor RMS "
            "| motor peak | µs/sample | x ABA |",
            "|---|---|---|---|---:|---:|---:|---:|---:|---:|",
        ]  # fmt: skip
        for row in self.rows:
            group = [r for r in self.rows if (r.case, r.setting) == (row.case, row.setting)]
            cells = []
            for key in ("link_rms", "link_peak", "motor_rms", "motor_peak"):
                value = getattr(row, key)
                text = "diverged" if not math.isfinite(value) else f"{value:.2e}"
                finite = [getattr(r, key) for r in group if math.isfinite(getattr(r, key))]
                if key.endswith("rms") and finite and value == min(finite) and len(group) > 1:
                    text = f"**{text}**"
                cells.append(text)
            lines.append(
                f"| {row.case} | {row.setting} | {row.estimator} | {row.parameter} | "
                + " | ".join(cells)
                + f" | {row.us_per_sample:.1f} | {row.aba_ratio:.1f} |"
            )
        for name, case in self.cases.items():
            if "aba_us" in case:
                lines.append("")
                lines.append(f"One bare `pin.aba` call on {name}: {case['aba_us']:.2f} µs "
                             "(median over the rows; each row's ratio uses its own "
                             "measurement).")  # fmt: skip
        lines.append("")
        for name, setting in self.settings.items():
            lines.append(f"- {name}: {setting['description']}")
        return "\n".join(lines) + "\n"

    def to_dict(self) -> dict:
        """Everything, JSON-serialisable."""
        return _jsonable({
            "rows": [row.describe() for row in self.rows],
            "cases": self.cases,
            "settings": self.settings,
            "options": self.options,
            "environment": self.environment,
        })  # fmt: skip

    def csv_text(self) -> str:
        """The table as CSV: one row per estimator, the columns of the Markdown table."""
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(_CSV_COLUMNS)
        for row in self.rows:
            values = row.describe()
            writer.writerow(["" if values[key] is None else (repr(values[key])
                             if isinstance(values[key], float) else values[key])
                             for key in _CSV_COLUMNS])  # fmt: skip
        return out.getvalue()

    def save(self, folder) -> dict:
        """Write comparison.md, .csv, .json and .png into ``folder``; returns their paths.

        Parameters
        ----------
        folder : str or path-like
            The output folder.
        """
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        paths = {
            "md": folder / "comparison.md",
            "csv": folder / "comparison.csv",
            "json": folder / "comparison.json",
            "png": folder / "comparison.png",
        }
        _write_text(paths["md"], self.table())
        _write_text(paths["csv"], self.csv_text())
        _write_text(paths["json"], json.dumps(self.to_dict(), indent=1, allow_nan=True) + "\n")
        self.plot(paths["png"])
        return paths

    def plot(self, path) -> Path:
        """Grouped bars of link- and motor-velocity RMS error, one panel per case, log scale.

        Parameters
        ----------
        path : str or path-like
            The image file to write.
        """
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        cases = list(dict.fromkeys(row.case for row in self.rows)) or list(self.cases)
        order = ("observer", "observer-designed", "finite-difference", "high-gain", "ekf")
        estimators = sorted(
            dict.fromkeys(row.estimator for row in self.rows),
            key=lambda name: order.index(name) if name in order else len(order),
        )  # the observer's two rows side by side, whichever setting has which
        figure = Figure(figsize=(11, 3.6 * max(len(cases), 1)), layout="constrained")
        FigureCanvasAgg(figure)
        colours = {"observer": "tab:red", "observer-designed": "tab:orange",
                   "finite-difference": "tab:blue", "high-gain": "tab:green",
                   "ekf": "tab:purple"}  # fmt: skip
        axes = figure.subplots(max(len(cases), 1), 1, squeeze=False)[:, 0]
        width = 0.8 / max(2 * len(estimators), 1)
        for axis, case in zip(axes, cases, strict=False):
            settings = list(dict.fromkeys(r.setting for r in self.rows if r.case == case))
            for j, estimator in enumerate(estimators):
                pairs = (("link_rms", None, "link"), ("motor_rms", "//", "motor"))
                for c, (key, hatch, channel) in enumerate(pairs):
                    values = []
                    for setting in settings:
                        match = [r for r in self.rows if (r.case, r.setting, r.estimator)
                                 == (case, setting, estimator)]  # fmt: skip
                        value = getattr(match[0], key) if match else math.nan
                        values.append(value if math.isfinite(value) and value > 0 else math.nan)
                    offset = (2 * j + c - len(estimators) + 0.5) * width
                    axis.bar(np.arange(len(settings)) + offset, values, width,
                             color=colours.get(estimator, f"C{j}"), hatch=hatch,
                             alpha=1.0 if hatch is None else 0.55, edgecolor="black",
                             linewidth=0.3, label=f"{estimator}, {channel}")  # fmt: skip
            axis.set_xticks(np.arange(len(settings)), settings)
            axis.set_yscale("log")
            axis.set_ylabel("velocity RMS error [rad/s]")
            title = self.cases.get(case, {}).get("title", case)
            axis.set_title(f"{title}: link (solid) and motor (hatched) velocity")
            axis.grid(axis="y", which="both", alpha=0.3)
        if cases:
            handles, labels = axes[0].get_legend_handles_labels()
            figure.legend(handles, labels, loc="outside lower center", ncol=5, fontsize="small")
        path = Path(path)
        temporary = path.with_name(f".{path.name}.tmp")
        figure.savefig(temporary, dpi=110, format="png")
        os.replace(temporary, path)
        return path


def _write_text(path: Path, text: str) -> None:
    temporary = path.with_name(f".{path.name}.tmp")
    temporary.write_text(text, encoding="utf-8")
    os.replace(temporary, path)
