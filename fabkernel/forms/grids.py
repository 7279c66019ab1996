"""Grids and supports between the rails of one body side (thesis 4.2.2, 4.2.3).

A ladder grid joins a chain of rails (e.g. right heel - knee - waist - shoulder). Every rail
is divided into ``m`` equal arc-length parts (``m`` even: the panels later take every second
division); at the ``m - 1`` inner division points straight bars join each rail to the next.
Each bar is drilled at ``n`` points, equally spaced along it; the ropes, the grid's
horizontal elements, run through the drill points of one level from bar to bar.

Supports are the same bars without ropes, loosely spaced, on the sides that carry no grid.
The end stations (fraction 0 and 1) are never used: the tube ends there are capped.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np

from ..errors import InputError
from .rails import Rail

Body = Literal["upper", "lower"]


@dataclass(frozen=True)
class Bar:
    """A straight bar from rail ``rails[0]`` to rail ``rails[1]`` (axis end points on the rails)."""

    id: str
    p0: tuple[float, float, float]
    p1: tuple[float, float, float]
    rails: tuple[str, str]
    role: Literal["grid", "support"]
    body: Body
    station: int
    drill_points: tuple[tuple[float, float, float], ...] = ()

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.subtract(self.p1, self.p0)))


@dataclass(frozen=True)
class Rope:
    id: str
    points: tuple[tuple[float, float, float], ...]  # through the drill points, bar to bar
    bay: tuple[str, str]
    level: int

    @property
    def length(self) -> float:
        p = np.asarray(self.points)
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


@dataclass(frozen=True)
class Grid:
    name: str
    rails: tuple[str, ...]
    bars: tuple[Bar, ...]
    ropes: tuple[Rope, ...]


def _check_chain(name: str, rails: Sequence[Rail]) -> None:
    if len(rails) < 2:
        raise InputError(f"{name}: needs a chain of at least 2 rails, got {len(rails)}")


def _tuple(p) -> tuple[float, float, float]:
    return (float(p[0]), float(p[1]), float(p[2]))


def _stations(name: str, field: str, count: int) -> np.ndarray:
    if int(count) != count or count < 2:
        raise InputError(f"{name}: {field} must be a whole number >= 2, got {count!r}")
    return np.arange(1, int(count)) / int(count)


def ladder_grid(name: str, rails: Sequence[Rail], *, m: int, n: int, body: Body) -> Grid:
    """Bars at the ``m - 1`` inner divisions of every rail, each drilled at ``n`` points, and
    the ropes through them."""
    _check_chain(name, rails)
    if m % 2:
        raise InputError(f"{name}: vertical subdivisions m must be even (the panels take every second one), got {m}")
    if int(n) != n or n < 1:
        raise InputError(f"{name}: horizontal subdivisions n must be a whole number >= 1, got {n!r}")
    u = grid_stations(name, m)
    at = [r.at(u) for r in rails]
    levels = np.arange(1, n + 1) / (n + 1)
    bars, ropes = [], []
    for i in range(len(rails) - 1):
        a, b = rails[i].label, rails[i + 1].label
        drill = at[i][:, None, :] + levels[None, :, None] * (at[i + 1] - at[i])[:, None, :]
        for k in range(len(u)):
            bars.append(
                Bar(f"{name}-{a}-{b}-{k + 1}", _tuple(at[i][k]), _tuple(at[i + 1][k]), (a, b), "grid", body,
                    k + 1, tuple(_tuple(p) for p in drill[k]))
            )
        for j in range(n):
            ropes.append(Rope(f"{name}-rope-{a}-{b}-{j + 1}", tuple(_tuple(p) for p in drill[:, j]), (a, b), j + 1))
    return Grid(name, tuple(r.label for r in rails), tuple(bars), tuple(ropes))


def supports(name: str, rails: Sequence[Rail], *, divisions: int, body: Body, avoid: Sequence[float] = ()) -> tuple[Bar, ...]:
    """``divisions - 1`` bars between each pair of consecutive rails, at equal arc-length divisions.

    ``avoid``: stations (arc fractions) a grid already takes on a rail the supports share with
    it; a support station within a quarter of the smallest step of one of them moves half a
    step along, so that the two bars do not land on the rail in the same place."""
    _check_chain(name, rails)
    u = support_stations(name, divisions, avoid)
    at = [r.at(u) for r in rails]
    out = []
    for i in range(len(rails) - 1):
        a, b = rails[i].label, rails[i + 1].label
        for k in range(len(u)):
            out.append(Bar(f"{name}-{a}-{b}-{k + 1}", _tuple(at[i][k]), _tuple(at[i + 1][k]), (a, b), "support", body, k + 1))
    return tuple(out)


def grid_stations(name: str, m: int) -> np.ndarray:
    """The arc fractions where a ladder grid of ``m`` subdivisions lands its bars on every rail."""
    return _stations(name, "vertical subdivisions m", m)


def support_stations(name: str, divisions: int, avoid: Sequence[float] = ()) -> np.ndarray:
    """The arc fractions of :func:`supports` (see there for ``avoid``)."""
    u = _stations(name, "support divisions", divisions)
    if len(avoid):
        g = np.sort(np.asarray(avoid, float))
        step = min(float(np.min(np.diff(np.r_[0.0, g, 1.0]))), 1.0 / divisions)
        near = np.min(np.abs(u[:, None] - g[None, :]), axis=1) < 0.25 * step
        u = np.where(near, u + 0.5 * step, u)
    return u
