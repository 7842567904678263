"""What every check shares: the tolerances (each with its reason), the :class:`Settings`,
and the result types: a :class:`Criterion` (a measured figure against its tolerance or
expectation), an :class:`Info` line (a figure reported without a pass/fail claim), a
:class:`Plot` (the data of one line or bar plot) and the :class:`CheckResult` they make up.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

ULP = 2.0**-24
"""Unit roundoff of float32 (half an ulp of 1): one float32 rounding moves a value by at most
this much, relatively."""
SHADER_RTOL = 1e-5
"""Exact Lambert render vs closed form, relative to the image's peak: the rasteriser
interpolates position and normal across a triangle in float32 (about 1e-6 of the triangle's
extent at a pixel centre) and the shader evaluates Eq. 1 in float32."""
PRODUCT_RTOL = 2 * ULP / (1 - ULP)
"""A ratio of two float32 renders that share the shading ``E`` and multiply it by the same
albedo: ``fl(rho E') / fl(rho E)`` against ``E' / E`` differs by two roundings."""
SUM_RTOL = 24 * ULP
"""Two ratios of float32 irradiances computed by different float32 operation sequences (other
light colours or intensities): the shader's irradiance, ambient + 2 lights, each term
``fl(fl(I c) cos)``, summed twice and times the albedo, plus the rounding of the uniforms,
is within 6 roundings of exact; a ratio of two within 12; two ratios of each other within 24."""
CHANGED = 1e-3
"""A pixel or texel whose ratio differs from 1 by at least this much is changed by the
expression; statistics over all face pixels would be dominated by the many the expression
leaves untouched (R = 1 exactly on both sides of a comparison)."""
TEXTURE_RTOL = 4 * ULP
"""Texture-space results stored as float32 (texture, ratio, product): up to 4 roundings."""


@dataclass(frozen=True)
class Settings:
    """How big the validation is. :meth:`quick` is the test-suite setting."""

    size: int = 256  # image size (px)
    subdivisions: int = 2  # head mesh level
    texture_size: int = 512  # UV-space resolution (texels) and albedo texture size
    expressions: tuple[str, ...] = ("smile", "frown", "raised_eyebrows", "sad")
    person_a: str = "erik"  # the source person A
    person_c: str = "diego"  # the identity the sweep blends A towards
    blend_steps: tuple[float, ...] = (0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1.0)
    yaws: tuple[float, ...] = (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0)
    light_angles: tuple[float, ...] = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0)
    random_textures: int = 2  # random albedo textures besides the skin tones
    mitsuba_size: int = 256
    mitsuba_subdivisions: int = 2
    mitsuba_spp: tuple[int, ...] = (4, 16, 64, 256)
    mitsuba_supersample: int = 7  # eri3d's box filter for the comparison with Mitsuba's
    mitsuba_center: bool = True  # also the pixel-centre comparison (no Monte Carlo noise)
    blender_size: int = 256  # Cycles vs eri3d (eri3d.validate.checks.blender)
    blender_spp: int = 32  # Cycles samples per pixel, per lamp
    blender_supersample: int = 7
    blender_presets: tuple[str, ...] = ("smile", "sad", "frown", "raised_eyebrows", "thinking", "surprise")

    @classmethod
    def quick(cls) -> Settings:
        """Small renders and sweeps (the test suite's setting, about a minute)."""
        return cls(
            size=128,
            subdivisions=1,
            texture_size=256,
            expressions=("smile", "frown"),
            blend_steps=(0.0, 0.5, 1.0),
            yaws=(0.0, 20.0, 40.0),
            light_angles=(0.0, 20.0, 40.0),
            random_textures=1,
            mitsuba_spp=(4, 16),
            mitsuba_supersample=5,
            mitsuba_center=False,
            blender_size=128,
            blender_spp=16,
            blender_supersample=5,
            blender_presets=("smile",),
        )


_OPS = {"<=": np.less_equal, "<": np.less, ">=": np.greater_equal, ">": np.greater}


@dataclass
class Criterion:
    """One measured figure against its tolerance or expectation: ``measured op limit``
    passes, ``op`` one of ``<=, <, >=, >``; a measured nan fails."""

    what: str
    measured: float
    op: str
    limit: float
    reason: str

    def __post_init__(self) -> None:
        if self.op not in _OPS:
            raise ValueError(f"Criterion {self.what!r}: op {self.op!r}; expected one of {', '.join(_OPS)}")

    @property
    def passed(self) -> bool:
        return bool(np.isfinite(self.measured) and _OPS[self.op](self.measured, self.limit))

    def as_dict(self) -> dict:
        """The JSON record of ``validation.json``: the fields and ``passed``."""
        return {**asdict(self), "passed": self.passed}


@dataclass
class Info:
    """A measured figure reported beside the criteria, without a pass/fail claim (``passed``
    is None): what the paper does not claim, or what a criterion's reader wants to know."""

    what: str
    measured: float
    reason: str

    passed = None

    def as_dict(self) -> dict:
        """The JSON record of ``validation.json``, in the criteria's form: ``op`` ``"info"``,
        ``limit`` 0 and ``passed`` null, so that readers of the file tell it by ``op``."""
        return {
            "what": self.what,
            "measured": self.measured,
            "op": "info",
            "limit": 0.0,
            "reason": self.reason,
            "passed": None,
        }


@dataclass(frozen=True)
class Plot:
    """The data of one plot (drawn by :func:`eri3d.validate.report.plot_figure`): either
    ``lines`` (label -> one y value per ``x``; ``annotate``: a label per point of the first
    line; ``logx`` base 2) or ``bars`` (label -> one value per ``groups`` entry); ``logy``
    for a log y axis."""

    name: str
    title: str
    ylabel: str
    xlabel: str = ""
    x: list = field(default_factory=list)
    lines: dict[str, list] = field(default_factory=dict)
    annotate: list[str] = field(default_factory=list)
    groups: list[str] = field(default_factory=list)
    bars: dict[str, list] = field(default_factory=dict)
    logx: bool = False
    logy: bool = False

    def __post_init__(self) -> None:
        if bool(self.lines) == bool(self.bars):
            raise ValueError(f"plot {self.name!r}: give lines (with x) or bars (with groups), one of them")
        want, series = (len(self.x), self.lines) if self.lines else (len(self.groups), self.bars)
        for label, values in series.items():
            if len(values) != want:
                raise ValueError(f"plot {self.name!r}: {label!r} has {len(values)} values for {want} points")

    @property
    def kind(self) -> str:
        """``"lines"`` or ``"bars"``."""
        return "bars" if self.bars else "lines"

    def as_dict(self) -> dict:
        """The plot's record in ``validation.json`` (``plot_data``): only the fields it uses."""
        if self.kind == "bars":
            doc = {"name": self.name, "kind": "bars", "title": self.title, "ylabel": self.ylabel}
            doc |= {"groups": list(self.groups), "bars": dict(self.bars)}
        else:
            doc = {"name": self.name, "title": self.title, "xlabel": self.xlabel, "ylabel": self.ylabel}
            doc |= {"x": list(self.x), "lines": dict(self.lines)}
            if self.annotate:
                doc["annotate"] = list(self.annotate)
            if self.logx:
                doc["logx"] = True
        if self.logy:
            doc["logy"] = True
        return doc


@dataclass
class CheckResult:
    """A named check: ``key``, ``title``, the ``equation`` it tests, its ``criteria`` (with
    the :class:`Info` lines among them, in the order they are reported), further measured
    ``figures`` (JSON-able), its :class:`Plot` list, ``skipped`` (the reason, when it could
    not run) and the run ``seconds``."""

    key: str
    title: str
    equation: str
    criteria: list[Criterion | Info] = field(default_factory=list)
    figures: dict = field(default_factory=dict)
    plots: list[Plot] = field(default_factory=list)
    skipped: str | None = None
    seconds: float = 0.0

    @property
    def passed(self) -> bool | None:
        """True / False, or None when skipped."""
        if self.skipped is not None:
            return None
        return all(c.passed is not False for c in self.criteria)

    @property
    def status(self) -> str:
        return {True: "pass", False: "fail", None: "skipped"}[self.passed]

    def criterion(self, what_prefix: str) -> Criterion | Info:
        """The criterion (or info line) whose ``what`` starts with ``what_prefix``."""
        return next(c for c in self.criteria if c.what.startswith(what_prefix))
