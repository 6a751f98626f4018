"""Read a motion-capture ``.c3d`` file (ezc3d): markers, force plates and analog channels, in
OpenSim's frame and SI units.

Frames. C3D labs usually have Z up; OpenSim models have Y up and walk along +X. The rotation
lab → OpenSim (:func:`lab_to_opensim`) puts the lab's vertical axis on +Y and the direction of
travel on +X, snapped to the nearest lab axis (labs align walkways with their axes), Z = X × Y:
a proper rotation, so positions, forces and moments all rotate with it. The vertical is the force
plates' normal (pointing to the markers' side), or the lab's Z without plates; the direction of
travel is the horizontal displacement of the markers' centroid from the first to the last frame.
Both can be given instead (``up``, ``forward``: ``"+z"``, ``"-x"``, ...).

Force plates. ezc3d returns each plate's reaction force (N) and moment about the plate centre
(N·mm) in the lab frame. The centre of pressure on the plate surface and the free moment follow
from the moment (:func:`centre_of_pressure`: p = c + n × M_c / (n·F), T = n·(M_c − (p − c) × F));
below ``threshold_n`` of normal force (default 20 N, the gait-event threshold) the plate is
unloaded: force, moment and free moment are set to zero and the centre of pressure holds its
nearest loaded value (no spikes from dividing noise by noise).

Time: frame ``i`` of the file is at ``(first_frame + i) / rate`` s, as
:func:`physinv.io.emg.read_emg` stamps the analog channels of the same file.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from physinv.errors import PhysinvInputError

__all__ = ["C3DTrial", "ForcePlate", "read_c3d", "lab_to_opensim", "centre_of_pressure", "write_trc",
           "DEFAULT_PLATE_THRESHOLD_N"]

DEFAULT_PLATE_THRESHOLD_N = 20.0
_UNIT_TO_M = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
_MOMENT_TO_NM = {"nmm": 1e-3, "nm": 1.0}
_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class ForcePlate:
    """One force plate in OpenSim's frame: reaction on the subject, thresholded.

    Attributes:
        index: plate number in the file (1-based, as C3D names them).
        time: [T] s, at the analog rate.
        force: [T, 3] N.
        cop: [T, 3] m, centre of pressure on the plate surface.
        torque: [T, 3] N·m, free moment (along the plate normal).
        centre: [3] m, plate surface centre; normal: [3] unit normal pointing up.
        loaded: [T] bool, normal force ≥ the threshold.
    """

    index: int
    time: np.ndarray
    force: np.ndarray
    cop: np.ndarray
    torque: np.ndarray
    centre: np.ndarray
    normal: np.ndarray
    loaded: np.ndarray
    threshold_n: float


@dataclass(frozen=True)
class C3DTrial:
    """Markers and force plates of a ``.c3d`` file in OpenSim's frame (m, N, N·m, s)."""

    path: Path
    time: np.ndarray  # [K] marker frames
    marker_names: tuple[str, ...]
    markers: np.ndarray  # [K, M, 3] m, NaN where a marker is missing
    plates: tuple[ForcePlate, ...]
    rotation: np.ndarray  # [3, 3] lab -> OpenSim: x_osim = rotation @ x_lab
    analog_labels: tuple[str, ...]
    notes: list[str] = field(default_factory=list)

    @property
    def rate(self) -> float:
        return float(1.0 / np.median(np.diff(self.time))) if self.time.size > 1 else float("nan")


def _axis(spec: str, where: str) -> np.ndarray:
    s = spec.strip().lower()
    sign = -1.0 if s.startswith("-") else 1.0
    s = s.lstrip("+-")
    if s not in _AXES:
        raise PhysinvInputError(f"{where}: axis {spec!r} must be one of +x, -x, +y, -y, +z, -z")
    v = np.zeros(3)
    v[_AXES[s]] = sign
    return v


def _snap(v: np.ndarray) -> np.ndarray:
    """The signed lab axis nearest to ``v``."""
    k = int(np.argmax(np.abs(v)))
    out = np.zeros(3)
    out[k] = np.sign(v[k]) or 1.0
    return out


def lab_to_opensim(up: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """Rotation R with R @ up = +Y and R @ forward = +X (forward made horizontal first)."""
    y = np.asarray(up, float) / np.linalg.norm(up)
    f = np.asarray(forward, float)
    x = f - (f @ y) * y
    if np.linalg.norm(x) < 1e-9:
        raise PhysinvInputError("c3d frame: the direction of travel is vertical; give forward= explicitly")
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    return np.stack([x, y, z])  # rows: OpenSim axes in lab coordinates


def centre_of_pressure(force: np.ndarray, moment_c: np.ndarray, centre: np.ndarray, normal: np.ndarray,
                       threshold_n: float = DEFAULT_PLATE_THRESHOLD_N) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cop [T, 3], free moment [T, 3], loaded [T]) of a wrench on a plane.

    ``force`` [T, 3] N and ``moment_c`` [T, 3] N·m about the plane point ``centre`` [3] m with unit
    ``normal`` [3]; p = c + n × M_c / (n·F), T = n (n·(M_c − (p − c) × F)). Samples with normal force
    below ``threshold_n`` are unloaded: free moment 0, centre of pressure held from the nearest
    loaded sample (the plate centre if none is loaded).
    """
    F = np.asarray(force, float)
    M = np.asarray(moment_c, float)
    n = np.asarray(normal, float)
    fn = F @ n
    loaded = fn >= threshold_n
    cop = np.tile(np.asarray(centre, float), (F.shape[0], 1))
    torque = np.zeros_like(F)
    if np.any(loaded):
        r = np.cross(n, M[loaded]) / fn[loaded, None]
        cop[loaded] = centre + r
        torque[loaded] = ((M[loaded] - np.cross(r, F[loaded])) @ n)[:, None] * n
        idx = np.flatnonzero(loaded)
        nearest = idx[np.clip(np.searchsorted(idx, np.arange(F.shape[0])), 0, idx.size - 1)]
        prev = idx[np.clip(np.searchsorted(idx, np.arange(F.shape[0])) - 1, 0, idx.size - 1)]
        k = np.arange(F.shape[0])
        pick = np.where(np.abs(prev - k) <= np.abs(nearest - k), prev, nearest)
        cop[~loaded] = cop[pick[~loaded]]
    return cop, torque, loaded


def _scale(units: str, where: str) -> float:
    u = units.strip().lower()
    if u not in _UNIT_TO_M:
        raise PhysinvInputError(f"{where}: unknown length unit {units!r} (expected mm, cm or m)")
    return _UNIT_TO_M[u]


def read_c3d(path: str | os.PathLike, *, up: str | None = None, forward: str | None = None,
             threshold_n: float = DEFAULT_PLATE_THRESHOLD_N) -> C3DTrial:
    """Markers and force plates of ``path`` in OpenSim's frame (see the module docstring)."""
    p = Path(path)
    if not p.is_file():
        raise PhysinvInputError(f"C3D file not found: {p}")
    try:
        import ezc3d
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise PhysinvInputError(f"{p}: reading .c3d needs ezc3d: pip install \"physinv[c3d]\"") from exc
    try:
        c = ezc3d.c3d(str(p), extract_forceplat_data=True)
    except Exception as exc:  # ezc3d raises plain RuntimeError/IOError on unreadable files
        raise PhysinvInputError(f"{p}: ezc3d cannot read this C3D file ({exc})") from None
    par = c["parameters"]
    names = tuple(str(s).strip() for s in par["POINT"]["LABELS"]["value"])
    pts = np.asarray(c["data"]["points"], float)[:3]  # [3, M, K] lab units
    if pts.shape[1] == 0 or pts.shape[2] < 2:
        raise PhysinvInputError(f"{p}: no marker trajectories (POINT) in this C3D file")
    rate = float(c["header"]["points"]["frame_rate"])
    first = int(c["header"]["points"]["first_frame"])
    K = pts.shape[2]
    time = (first + np.arange(K)) / rate
    s = _scale(str(par["POINT"]["UNITS"]["value"][0]), f"{p} POINT:UNITS")
    X = np.transpose(pts, (2, 1, 0)) * s  # [K, M, 3] m, lab frame
    X[np.all(X == 0.0, axis=2)] = np.nan  # C3D writes missing markers as zeros in some systems
    notes: list[str] = []
    platforms = list(c["data"].get("platform") or [])
    plate_geo = []
    for q in platforms:
        ps = _scale(str(q.get("unit_position", "mm")), f"{p} FORCE_PLATFORM")
        corners = np.asarray(q["corners"], float).T * ps  # [4, 3]
        centre = corners.mean(axis=0)
        nrm = np.cross(corners[0] - corners[1], corners[0] - corners[3])
        plate_geo.append((centre, nrm / np.linalg.norm(nrm)))
    if up is not None:
        up_v = _axis(up, f"{p} up")
    elif plate_geo:
        nrm = plate_geo[0][1]
        level = plate_geo[0][0] @ nrm
        above = np.nanmean(X.reshape(-1, 3) @ nrm) - level
        up_v = _snap(nrm if above > 0 else -nrm)
    else:
        up_v = np.array([0.0, 0.0, 1.0])
        notes.append(f"{p}: no force plates; the vertical is taken as the lab's +Z (give up= otherwise)")
    if forward is not None:
        fwd = _axis(forward, f"{p} forward")
    else:
        centroid = np.nanmean(X, axis=1)  # [K, 3]
        ok = np.flatnonzero(np.all(np.isfinite(centroid), axis=1))
        if ok.size < 2:
            raise PhysinvInputError(f"{p}: too few frames with markers to find the direction of travel; give forward=")
        d = centroid[ok[-1]] - centroid[ok[0]]
        d = d - (d @ up_v) * up_v
        fwd = _snap(d)
    R = lab_to_opensim(up_v, fwd)
    markers = X @ R.T
    plates = []
    arate = float(c["header"]["analogs"]["frame_rate"])
    for i, (q, (centre, nrm)) in enumerate(zip(platforms, plate_geo)):
        mu = str(q.get("unit_moment", "Nmm")).strip().lower()
        if mu not in _MOMENT_TO_NM:
            raise PhysinvInputError(f"{p}: plate {i + 1}: unknown moment unit {mu!r} (expected Nmm or Nm)")
        ms = _MOMENT_TO_NM[mu]
        F = np.asarray(q["force"], float).T  # [T, 3] lab, reaction on the subject
        Mc = np.asarray(q["moment"], float).T * ms  # about the plate centre, lab frame
        n = nrm if nrm @ up_v > 0 else -nrm
        T = F.shape[0]
        ta = first / rate + np.arange(T) / arate
        Fo, Mo, co, no = F @ R.T, Mc @ R.T, R @ centre, R @ n
        cop, torque, loaded = centre_of_pressure(Fo, Mo, co, no, threshold_n)
        Fo = np.where(loaded[:, None], Fo, 0.0)
        plates.append(ForcePlate(i + 1, ta, Fo, cop, torque, co, no, loaded, float(threshold_n)))
    labels = tuple(str(x).strip() for x in par.get("ANALOG", {}).get("LABELS", {}).get("value", []))
    return C3DTrial(p, time, names, markers, tuple(plates), R, labels, notes)


def write_trc(path: str | os.PathLike, time: np.ndarray, names: Sequence[str], markers: np.ndarray) -> Path:
    """A TRC marker file (m) for OpenSim: ``markers`` [K, M, 3]; missing markers written NaN
    (OpenSim's TRC reader drops trailing blank fields, so blanks would shift the columns)."""
    from physinv.atomic import atomic_write

    t = np.asarray(time, float)
    X = np.asarray(markers, float)
    K, M = X.shape[:2]
    rate = 1.0 / float(np.median(np.diff(t))) if K > 1 else 1.0
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{Path(path).name}",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
             f"{rate:.6g}\t{rate:.6g}\t{K}\t{M}\tm\t{rate:.6g}\t1\t{K}",
             "Frame#\tTime\t" + "\t".join(f"{n}\t\t" for n in names),
             "\t\t" + "\t".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(M)), ""]
    for k in range(K):
        vals = "\t".join("\t".join(f"{v:.8f}" if np.isfinite(v) else "NaN" for v in X[k, m]) for m in range(M))
        lines.append(f"{k + 1}\t{t[k]:.8f}\t{vals}")
    text = "\n".join(lines) + "\n"
    return atomic_write(Path(path), lambda f: f.write(text.encode("utf-8")))
