"""Poses of frames over time for the bag reader: planar (x, y, yaw) and 3-D (the transforms'
full rotations), interpolated between samples and composed along a chain of frames, and the
planar laser poses they give (upright, seen mirrored, or a tilted laser refused)."""

from __future__ import annotations

import math
import os
from collections.abc import Collection
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._shared.types import BoolArray, FloatArray
from ..errors import InputError
from .laser import quaternion_to_yaw, yaw_to_quaternion


# -- 2-D poses ----------------------------------------------------------------------------------
def _wrap(a: FloatArray) -> FloatArray:
    return np.arctan2(np.sin(a), np.cos(a))


def _compose(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a (+) b`` for ``(n, 3)`` poses ``x, y, yaw``: b expressed in a's frame."""
    c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
    return np.column_stack([a[:, 0] + c * b[:, 0] - s * b[:, 1],
                            a[:, 1] + s * b[:, 0] + c * b[:, 1],
                            a[:, 2] + b[:, 2]])


def _weights(stamps: NDArray[np.int64], at: NDArray[np.int64]
             ) -> tuple[NDArray[np.intp], NDArray[np.intp], FloatArray]:
    """The samples ``lo, hi`` around each time of ``at`` and the weight of ``hi`` in [0, 1]."""
    n = len(stamps)
    hi = np.clip(np.searchsorted(stamps, at, side="right"), 1, n - 1)
    lo = hi - 1
    t0, t1 = stamps[lo], stamps[hi]
    span = (t1 - t0).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.where(span > 0, (at - t0).astype(np.float64) / span, 0.0)
    return lo, hi, np.clip(w, 0.0, 1.0)


def _interpolate(stamps: NDArray[np.int64], poses: FloatArray, at: NDArray[np.int64]) -> FloatArray:
    """Poses at the times ``at`` [ns]: linear in ``x, y`` and in the (shorter) angle between the
    two samples around each time; the sample itself at an equal stamp; clamped outside.

    >>> st = np.array([0, 10], dtype=np.int64)
    >>> ps = np.array([[0.0, 0.0, 3.0], [1.0, 2.0, -3.0]])
    >>> np.round(_interpolate(st, ps, np.array([-5, 0, 5, 20], dtype=np.int64)), 6).tolist()
    [[0.0, 0.0, 3.0], [0.0, 0.0, 3.0], [0.5, 1.0, 3.141593], [1.0, 2.0, -3.0]]
    """
    if len(stamps) == 1:
        return np.repeat(poses[:1], len(at), axis=0)
    lo, hi, w = _weights(stamps, at)
    a, b = poses[lo], poses[hi]
    out = np.empty((len(at), 3))
    out[:, :2] = a[:, :2] + w[:, None] * (b[:, :2] - a[:, :2])
    out[:, 2] = a[:, 2] + w * _wrap(b[:, 2] - a[:, 2])
    exact_b = w == 1.0
    out[exact_b] = b[exact_b]
    return out


# -- 3-D rotations --------------------------------------------------------------------------------
#: A laser whose z axis is within this angle [degrees] of straight up scans a level plane; within
#: it of straight down, a level plane seen from below (an upside-down laser: its scan is read
#: mirrored). Any other laser is tilted and its returns are no planar scan.
LEVEL_TOLERANCE_DEG = 5.0


def _slerp(q0: FloatArray, q1: FloatArray, w: FloatArray) -> FloatArray:
    """Unit quaternions ``(n, 4)`` (x, y, z, w) a fraction ``w`` of the shorter arc from q0 to q1."""
    q0 = q0 / np.linalg.norm(q0, axis=1, keepdims=True)
    q1 = q1 / np.linalg.norm(q1, axis=1, keepdims=True)
    dot = np.sum(q0 * q1, axis=1)
    q1 = np.where((dot < 0)[:, None], -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    small = sin < 1e-9
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.where(small, 1.0 - w, np.sin((1.0 - w) * theta) / sin)
        b = np.where(small, w, np.sin(w * theta) / sin)
    q = a[:, None] * q0 + b[:, None] * q1
    out: FloatArray = q / np.linalg.norm(q, axis=1, keepdims=True)
    return out


def _rotation(q: FloatArray) -> FloatArray:
    """``(n, 3, 3)`` rotation matrices of quaternions ``(n, 4)`` (x, y, z, w; normalised here)."""
    n = np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = (q / np.where(n > 0, n, 1.0)).T
    out: FloatArray = np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=1)
    return out


@dataclass(frozen=True, eq=False)
class _Track:
    """A frame's pose at the scan times, two ways: ``planar`` ``(n, 3)`` x, y, yaw (rotations
    about z only, the heading of every quaternion), and the full 3-D ``trans`` ``(n, 3)`` and
    ``rot`` ``(n, 3, 3)``. ``level``: every rotation that went into it was about z alone, so
    ``planar`` is exact (and is used, bit for bit what it always was). ``covered``: the times
    at which every transform that went into it was interpolated between samples, not held at
    its first or last one (a static transform covers every time)."""

    planar: FloatArray
    trans: FloatArray
    rot: FloatArray
    level: bool
    covered: BoolArray

    def then(self, b: _Track) -> _Track:
        """``self (+) b``: b expressed in self's frame."""
        return _Track(planar=_compose(self.planar, b.planar),
                      trans=self.trans + np.einsum("nij,nj->ni", self.rot, b.trans),
                      rot=np.einsum("nij,njk->nik", self.rot, b.rot), level=self.level and b.level,
                      covered=self.covered & b.covered)

    def subset(self, keep: BoolArray) -> _Track:
        """The track at the times where ``keep`` is true."""
        return _Track(planar=self.planar[keep], trans=self.trans[keep], rot=self.rot[keep],
                      level=self.level, covered=self.covered[keep])


def _track(stamps: NDArray[np.int64], p7: FloatArray, at: NDArray[np.int64], *,
           timeless: bool = False) -> _Track:
    """The :class:`_Track` at the times ``at`` of samples ``(k, 7)`` (x, y, z, qx, qy, qz, qw)
    taken at ``stamps``: interpolated linearly in position, along the shorter arc in rotation.
    It covers the times within the samples' span, or every time when ``timeless`` (a static
    transform)."""
    planar = _interpolate(stamps, _planar(p7), at)
    if len(stamps) == 1:
        trans, quat = np.repeat(p7[:1, :3], len(at), axis=0), np.repeat(p7[:1, 3:], len(at), axis=0)
    else:
        lo, hi, w = _weights(stamps, at)
        a, b = p7[lo], p7[hi]
        trans = a[:, :3] + w[:, None] * (b[:, :3] - a[:, :3])
        quat = _slerp(a[:, 3:], b[:, 3:], w)
        exact_b = w == 1.0
        trans[exact_b], quat[exact_b] = b[exact_b, :3], b[exact_b, 3:]
    covered = (np.ones(len(at), dtype=bool) if timeless
               else (at >= stamps[0]) & (at <= stamps[-1]))
    return _Track(planar=planar, trans=trans, rot=_rotation(quat),
                  level=not bool(np.any(p7[:, 3:5])), covered=covered)


def _fixed(offset: tuple[float, float, float], n: int) -> _Track:
    """The fixed planar pose ``offset`` (x, y, yaw) as a track of ``n`` samples."""
    x, y, yaw = offset
    p7 = np.array([[x, y, 0.0, *yaw_to_quaternion(yaw)]])
    return _Track(planar=np.repeat(np.array([offset], dtype=np.float64), n, axis=0),
                  trans=np.repeat(p7[:, :3], n, axis=0), rot=np.repeat(_rotation(p7[:, 3:]), n, axis=0),
                  level=True, covered=np.ones(n, dtype=bool))


def _with_offset(track: _Track, offset: tuple[float, float, float]) -> _Track:
    if offset == (0.0, 0.0, 0.0):
        return track
    return track.then(_fixed(offset, len(track.planar)))


def _offset(src: os.PathLike[str] | str, base_to_laser: object) -> tuple[float, float, float]:
    """``base_to_laser`` as three finite floats ``(x, y, yaw)``; ``(0, 0, 0)`` for None."""
    if base_to_laser is None:
        return (0.0, 0.0, 0.0)
    what = f"{os.fspath(src)}: base_to_laser: expected"
    try:
        offset = tuple(float(v) for v in base_to_laser)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise InputError(f"{what} (x, y, yaw), got {base_to_laser!r}") from None
    if len(offset) != 3 or not all(math.isfinite(v) for v in offset):
        raise InputError(f"{what} three finite numbers, got {base_to_laser!r}")
    return (offset[0], offset[1], offset[2])


def _planar(p7: FloatArray) -> FloatArray:
    """``(k, 3)`` x, y, yaw of poses ``(k, 7)``: the heading of each quaternion, as the
    bag reader's ``_pose7_of`` gives them."""
    return np.array([[float(r[0]), float(r[1]),
                      quaternion_to_yaw(float(r[3]), float(r[4]), float(r[5]), float(r[6]))]
                     for r in p7], dtype=np.float64).reshape(-1, 3)


def _laser_poses(src: os.PathLike[str] | str, topic: str, frame: str, track: _Track,
                 index: NDArray[np.intp] | None = None) -> tuple[FloatArray, BoolArray]:
    """The planar laser poses ``(n, 3)`` of a track and which scans are seen mirrored.

    A track of rotations about z alone gives its planar poses as they are. Otherwise the laser's
    z axis decides: within :data:`LEVEL_TOLERANCE_DEG` of up, the laser is upright; of down, it
    is upside down (its beams turn clockwise in the world: mirrored); the heading is that of the
    laser's x axis projected on the ground plane. Any other laser is tilted: an InputError.
    """
    n = len(track.planar)
    if track.level:
        return track.planar, np.zeros(n, dtype=bool)
    up = track.rot[:, 2, 2]  # the world z component of the laser's z axis
    tilt = np.degrees(np.arccos(np.clip(np.abs(up), 0.0, 1.0)))
    bad = np.nonzero(tilt > LEVEL_TOLERANCE_DEG)[0]
    if len(bad):
        k = int(bad[np.argmax(tilt[bad])])
        raise InputError(f"{os.fspath(src)}: topic {topic}: laser frame {frame!r} is tilted "
                         f"{tilt[k]:.1f} degrees from level at scan "
                         f"{k if index is None else int(index[k])} (more than "
                         f"{LEVEL_TOLERANCE_DEG:g}); a tilted 2-D laser's returns are no planar scan")
    yaw = np.arctan2(track.rot[:, 1, 0], track.rot[:, 0, 0])
    return np.column_stack([track.trans[:, :2], yaw]), up < 0


# -- tf chains ----------------------------------------------------------------------------------
_Samples = list[tuple[int, tuple[float, ...]]]
_Edges = dict[str, tuple[str, _Samples]]  # child -> (parent, [(stamp ns, (x, y, z, qx, qy, qz, qw))])


def _series(samples: _Samples) -> tuple[NDArray[np.int64], FloatArray]:
    samples = sorted(samples, key=lambda s: s[0])
    return (np.array([s[0] for s in samples], dtype=np.int64),
            np.array([s[1] for s in samples], dtype=np.float64).reshape(-1, 7))


def _chain(edges: _Edges, frame: str) -> list[str]:
    """The frames from the root of ``frame``'s tf tree down to ``frame`` (just ``[frame]``
    when no transform has it as child)."""
    chain = [frame]
    while chain[-1] in edges and edges[chain[-1]][0] not in chain:
        chain.append(edges[chain[-1]][0])
    chain.reverse()  # root first
    return chain


def _chain_track(edges: _Edges, chain: list[str], at: NDArray[np.int64],
                 static: Collection[str] = ()) -> _Track:
    """The pose of ``chain[-1]`` in ``chain[0]``'s frame at the times ``at``: the transforms
    along the chain (at least two frames), each interpolated, composed; those of the
    ``static`` frames hold at every time."""
    pose: _Track | None = None
    for child in chain[1:]:
        p = _track(*_series(edges[child][1]), at, timeless=child in static)
        pose = p if pose is None else pose.then(p)
    assert pose is not None
    return pose
