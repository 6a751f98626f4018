"""Muscle paths in the OpenSim worker: spanned coordinates, and lengths / speeds / moment arms.

Runs inside the worker process (``osim`` is the imported ``opensim`` module, passed in; this module
imports only numpy and the standard library).

*Spanned coordinates.* A muscle can only have a moment arm about the coordinates of the joints
between the bodies its path touches (path points, moving/conditional points' coordinates, wrap
objects' bodies), plus the independent coordinate of a coupled (dependent) one. That set comes
from the model's topology, so a muscle whose moment arm is zero at some poses (a wrapping path
that leaves its cylinder, a conditional via point) keeps its coordinate. It is then checked at a
few poses against OpenSim's ``computeMomentArm`` (every free coordinate at the first pose): a
nonzero moment arm about a coordinate the topology missed is added (and reported), never dropped.

*Moment arms.* ``computeMomentArm`` costs ~0.1 ms a call; the geometric definition
``r_j = -dL/dq_j`` along the coordinate's motion (with coupled coordinates following their coupler)
is OpenSim's own lengthening speed with that unit speed: one ``realizeVelocity`` per spanned
coordinate and frame serves every muscle at once. Both agree to ~1e-15 m on well-behaved paths;
a muscle where they differ at the check poses (by more than `AGREE_TOL_M`, e.g. an ill-posed wrap)
is evaluated with ``computeMomentArm`` at every frame, so the result is always OpenSim's.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: |moment arm| (m) above which a coordinate counts as spanned at a check pose
NONZERO_TOL_M = 1e-9
#: max |velocity-based - computeMomentArm| (m) for a muscle to use the velocity-based evaluation
AGREE_TOL_M = 1e-9
#: max |numpy - OpenSim| (m) of path polynomials at the check poses for the numpy evaluation to be used
POLYNOMIAL_TOL_M = 1e-9


@dataclass
class Spanning:
    """Per muscle: indices (into the free coordinates) of the coordinates it spans, and how its moment
    arms are evaluated ('velocity' or 'computeMomentArm')."""

    coords: list[list[int]]
    method: list[str]
    added_numerically: list[tuple[str, str, float]] = field(default_factory=list)
    max_velocity_vs_cma_m: float = 0.0

    def to_json(self) -> dict:
        return dict(coords=self.coords, method=self.method, added_numerically=self.added_numerically,
                    max_velocity_vs_cma_m=self.max_velocity_vs_cma_m)


# ----------------------------------------------------------------------------- topology
def _joint_tree(model) -> dict[str, tuple[str, list[str]]]:
    """child body -> (parent body, coordinate names of the joint between them)."""
    tree = {}
    js = model.getJointSet()
    for k in range(js.getSize()):
        j = js.get(k)
        child = j.getChildFrame().findBaseFrame().getName()
        parent = j.getParentFrame().findBaseFrame().getName()
        tree[child] = (parent, [j.get_coordinates(i).getName() for i in range(j.numCoordinates())])
    return tree


def _chain(tree, body: str) -> list[str]:
    out = [body]
    while out[-1] in tree and len(out) <= len(tree) + 1:
        out.append(tree[out[-1]][0])
    return out


def _coordinates_between(tree, bodies: set[str]) -> set[str]:
    """Coordinates of every joint on the tree paths joining ``bodies``."""
    bodies = list(bodies)
    if len(bodies) < 2:
        return set()
    chains = [_chain(tree, b) for b in bodies]
    common = set(chains[0]).intersection(*map(set, chains[1:]))
    out: set[str] = set()
    for ch in chains:
        for b in ch:
            if b in common:
                break
            out.update(tree[b][1])
    return out


def _fbp_coordinates(fbp) -> list[str]:
    return [str(p).rstrip("/").split("/")[-1] for p in fbp.getCoordinatePaths()]


def _path_bodies_and_coordinates(osim, muscle) -> tuple[set[str], set[str], list[str] | None]:
    """(bodies, coordinates named by path points, FunctionBasedPath coordinates or None)."""
    path = muscle.updPath()
    fbp = osim.FunctionBasedPath.safeDownCast(path)
    if fbp is not None:
        return set(), set(), _fbp_coordinates(fbp)
    gp = osim.GeometryPath.safeDownCast(path)
    if gp is None:
        raise ValueError(f"muscle {muscle.getName()!r}: path type {path.getConcreteClassName()} is not supported")
    bodies, coords = set(), set()
    pps = gp.getPathPointSet()
    for k in range(pps.getSize()):
        pp = pps.get(k)
        bodies.add(pp.getParentFrame().findBaseFrame().getName())
        mpp = osim.MovingPathPoint.safeDownCast(pp)
        if mpp is not None:
            for get in (mpp.getXCoordinate, mpp.getYCoordinate, mpp.getZCoordinate):
                try:
                    coords.add(get().getName())
                except Exception:  # an axis without a coordinate function
                    pass
        cpp = osim.ConditionalPathPoint.safeDownCast(pp)
        if cpp is not None:
            coords.add(cpp.getCoordinate().getName())
    ws = gp.getWrapSet()
    for k in range(ws.getSize()):
        bodies.add(ws.get(k).getWrapObject().getFrame().findBaseFrame().getName())
    return bodies, coords, None


def topological_spans(osim, model, free_names: list[str], independent_of: dict[str, str]) -> list[set[str]]:
    """For each muscle, the free coordinates its path can move (from the model's topology).

    ``independent_of`` maps a dependent (coupled) coordinate to its independent one.
    """
    tree = _joint_tree(model)
    free = set(free_names)
    muscles = model.getMuscles()
    out = []
    for i in range(muscles.getSize()):
        bodies, coords, fbp_coords = _path_bodies_and_coordinates(osim, muscles.get(i))
        cand = set(fbp_coords) if fbp_coords is not None else _coordinates_between(tree, bodies) | coords
        cand |= {independent_of[c] for c in cand if c in independent_of}
        out.append({c for c in cand if c in free})
    return out


# ----------------------------------------------------------------------------- evaluation
class PathEvaluator:
    """Lengths, lengthening speeds and moment arms of all muscles of ``model`` at given (q, qdot).

    ``coords_all``: the model's coordinates (the columns of Q / QD); ``free``: indices of the free ones;
    ``couplers``: dicts with dependent, independent, fn (d dep / d ind at the independent value).
    """

    def __init__(self, osim, model, state, coords_all, free, couplers):
        self.osim, self.model, self.state = osim, model, state
        self.coords = coords_all
        self.free = list(free)
        self.muscles = model.getMuscles()
        self.M = self.muscles.getSize()
        self._mus = [self.muscles.get(i) for i in range(self.M)]
        names = [c.getName() for c in coords_all]
        # dependent coordinates driven by each free coordinate: (column of dependent, column of independent, fn)
        self._deps = {j: [] for j in self.free}
        for c in couplers:
            ji = names.index(c["independent"])
            if ji in self._deps:
                self._deps[ji].append((names.index(c["dependent"]), c["fn"]))

    def set_pose(self, q: np.ndarray, qd: np.ndarray | None, t: float = 0.0) -> None:
        s = self.state
        s.setTime(float(t))
        for j, c in enumerate(self.coords):
            c.setValue(s, float(q[j]), False)
            c.setSpeedValue(s, 0.0 if qd is None else float(qd[j]))

    def _unit_speed(self, j: int, q: np.ndarray) -> None:
        s = self.state
        for c in self.coords:
            c.setSpeedValue(s, 0.0)
        self.coords[j].setSpeedValue(s, 1.0)
        for jd, fn in self._deps[j]:
            self.coords[jd].setSpeedValue(s, float(fn(float(q[j]))))

    def velocity_moment_arms(self, q: np.ndarray, muscles_of: dict[int, list[int]]) -> dict[tuple[int, int], float]:
        """r[(muscle, free index)] = -dL/dq along coordinate free[jj] (pose already set), for the
        muscles listed in ``muscles_of[jj]``. Leaves the speeds zero."""
        out = {}
        for jj, mus in muscles_of.items():
            if not mus:
                continue
            self._unit_speed(self.free[jj], q)
            self.model.realizeVelocity(self.state)
            for i in mus:
                out[(i, jj)] = -self._mus[i].getLengtheningSpeed(self.state)
        for c in self.coords:
            c.setSpeedValue(self.state, 0.0)
        return out

    def cma(self, i: int, jj: int) -> float:
        return self._mus[i].computeMomentArm(self.state, self.coords[self.free[jj]])

    def detect(self, poses: np.ndarray, topo: list[set[str]], free_names: list[str]) -> Spanning:
        """Spanned coordinates: the topology's, plus any free coordinate with |computeMomentArm| >
        NONZERO_TOL_M at one of ``poses`` [K, all coordinates] (every coordinate at the first pose; at the
        others those spanned so far or with a nonzero velocity-based moment arm, which costs ~1/25 of
        computeMomentArm); and per muscle the evaluation method."""
        J = len(self.free)
        spans = [{free_names.index(c) for c in topo[i]} for i in range(self.M)]
        added = []
        max_dev = np.zeros(self.M)
        every = {jj: list(range(self.M)) for jj in range(J)}
        for k, q in enumerate(poses):
            self.set_pose(q, None)
            self.model.realizePosition(self.state)
            vel = self.velocity_moment_arms(q, every)
            self.model.realizePosition(self.state)
            for i in range(self.M):
                for jj in range(J):
                    if k > 0 and jj not in spans[i] and abs(vel[(i, jj)]) <= NONZERO_TOL_M:
                        continue
                    r = self.cma(i, jj)
                    if abs(r) > NONZERO_TOL_M and jj not in spans[i]:
                        spans[i].add(jj)
                        added.append((self._mus[i].getName(), free_names[jj], float(r)))
                    if jj in spans[i] or abs(vel[(i, jj)]) > NONZERO_TOL_M:
                        max_dev[i] = max(max_dev[i], abs(vel[(i, jj)] - r))
        method = ["velocity" if max_dev[i] <= AGREE_TOL_M else "computeMomentArm" for i in range(self.M)]
        agree = [max_dev[i] for i in range(self.M) if method[i] == "velocity"]
        return Spanning(coords=[sorted(s) for s in spans], method=method, added_numerically=added,
                        max_velocity_vs_cma_m=float(max(agree, default=0.0)))

    def evaluate(self, Q: np.ndarray, QD: np.ndarray, times: np.ndarray, spanning: Spanning,
                 at_frame=None, *, muscles: list[int] | None = None, speeds: bool = True
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lmt [T, M], vmt [T, M], moment_arm [T, M, J]) at the rows of Q/QD [T, all coordinates].

        ``at_frame(it)`` is called with the model realized to Velocity at the measured speeds (fiber
        quantities are read there). ``muscles``: evaluate the lengths and speeds of these only (the
        others stay 0; moment arms follow ``spanning``); ``speeds`` False: no speeds (vmt 0), one
        realization less per row (the path tables need lengths and moment arms only)."""
        if at_frame is not None and not speeds:
            raise ValueError("PathEvaluator.evaluate: at_frame needs the speeds (speeds=True)")
        which = range(self.M) if muscles is None else list(muscles)
        T, J = Q.shape[0], len(self.free)
        LMT, VMT, R = np.zeros((T, self.M)), np.zeros((T, self.M)), np.zeros((T, self.M, J))
        by_vel = {jj: [] for jj in range(J)}
        by_cma = []
        for i, (cs, how) in enumerate(zip(spanning.coords, spanning.method)):
            for jj in cs:
                (by_vel[jj].append(i) if how == "velocity" else by_cma.append((i, jj)))
        for it in range(T):
            self.set_pose(Q[it], None, times[it])
            self.model.realizePosition(self.state)
            for i in which:
                LMT[it, i] = self._mus[i].getLength(self.state)
            for (i, jj), r in self.velocity_moment_arms(Q[it], by_vel).items():
                R[it, i, jj] = r
            for i, jj in by_cma:
                R[it, i, jj] = self.cma(i, jj)
            if not speeds:
                continue
            for j, c in enumerate(self.coords):
                c.setSpeedValue(self.state, float(QD[it, j]))
            self.model.realizeVelocity(self.state)
            for i in which:
                VMT[it, i] = self._mus[i].getLengtheningSpeed(self.state)
            if at_frame is not None:
                at_frame(it)
        return LMT, VMT, R


# ----------------------------------------------------------------------------- per-model analysis
def read_polynomials(osim, model, coord_names: list[str]) -> list[dict] | None:
    """Each muscle's FunctionBasedPath polynomial (coordinates, order, coefficients), or None unless
    every muscle has a FunctionBasedPath whose length is a MultivariatePolynomialFunction without
    separate moment-arm or speed functions."""
    muscles = model.getMuscles()
    out = []
    for i in range(muscles.getSize()):
        fbp = osim.FunctionBasedPath.safeDownCast(muscles.get(i).updPath())
        if fbp is None:
            return None
        if (fbp.getPropertyByName("moment_arm_functions").size()
                or fbp.getPropertyByName("lengthening_speed_function").size()):
            return None
        f = osim.MultivariatePolynomialFunction.safeDownCast(fbp.get_length_function())
        if f is None:
            return None
        names = _fbp_coordinates(fbp)
        if any(n not in coord_names for n in names) or f.getDimension() != len(names):
            return None
        out.append(dict(coordinates=names, order=int(f.getOrder()),
                        coefficients=[float(x) for x in f.getCoefficients().to_numpy()]))
    return out


def polynomials_for(polys: list[dict], coord_names: list[str]):
    from physinv.io.opensim.polynomial_paths import Polynomial

    return [Polynomial(tuple(coord_names.index(n) for n in p["coordinates"]), p["order"],
                       np.asarray(p["coefficients"], dtype=float)) for p in polys]


def _opensim_values(ev: PathEvaluator, poses: np.ndarray, pairs: list[tuple[int, int]]):
    """lengths [K, M] and computeMomentArm [K, len(pairs)] at poses [K, all coordinates of ev's model]."""
    L = np.zeros((len(poses), ev.M))
    R = np.zeros((len(poses), len(pairs)))
    for k, q in enumerate(poses):
        ev.set_pose(q, None)
        ev.model.realizePosition(ev.state)
        L[k] = [m.getLength(ev.state) for m in ev._mus]
        R[k] = [ev.cma(i, jj) for i, jj in pairs]
    return L, R


def analyse_paths(osim, model, state, coords_all, free, couplers, poses: np.ndarray,
                  geometric: tuple | None = None) -> dict:
    """What the cache keeps about the muscle paths of ``model`` (JSON-able):

    ``spanning`` (names of the free coordinates each muscle spans, evaluation method, coordinates
    found only numerically, max velocity-vs-computeMomentArm difference at ``poses``),
    ``polynomials`` (None for other paths) with ``polynomial_vs_opensim`` (max |numpy - OpenSim| of
    lengths and moment arms at ``poses``), and ``fit_vs_geometric`` (max |polynomial - geometric path|)
    when ``geometric`` = (model, state) with the original GeometryPaths is given.
    """
    names = [c.getName() for c in coords_all]
    free_names = [names[j] for j in free]
    independent_of = {c["dependent"]: c["independent"] for c in couplers}
    topo = topological_spans(osim, model, free_names, independent_of)
    ev = PathEvaluator(osim, model, state, coords_all, free, couplers)
    sp = ev.detect(poses, topo, free_names)
    pairs = [(i, jj) for i, cs in enumerate(sp.coords) for jj in cs]
    meta: dict = dict(spanning=dict(sp.to_json(), coords=[[free_names[jj] for jj in cs] for cs in sp.coords]),
                      muscles=[m.getName() for m in ev._mus], check_poses=int(len(poses)),
                      polynomials=read_polynomials(osim, model, names))
    if meta["polynomials"] is None:
        return meta
    from physinv.io.opensim.polynomial_paths import evaluate

    Lp, _, Rp = evaluate(polynomials_for(meta["polynomials"], names), free, poses, np.zeros_like(poses))
    Rp_pairs = np.array([[Rp[k, i, jj] for i, jj in pairs] for k in range(len(poses))])
    Lo, Ro = _opensim_values(ev, poses, pairs)
    meta["polynomial_vs_opensim"] = dict(length_m=float(np.abs(Lp - Lo).max()),
                                         moment_arm_m=float(np.abs(Rp_pairs - Ro).max(initial=0.0)))
    if max(meta["polynomial_vs_opensim"].values()) > POLYNOMIAL_TOL_M:
        # not the polynomial OpenSim evaluates (another term order?): let OpenSim evaluate the paths
        meta["polynomials"] = None
        return meta
    if geometric is not None:
        gmodel, gstate = geometric
        gcoords = [gmodel.getCoordinateSet().get(k) for k in range(gmodel.getCoordinateSet().getSize())]
        gnames = [c.getName() for c in gcoords]
        gfree = [gnames.index(n) for n in free_names if n in gnames]
        gev = PathEvaluator(osim, gmodel, gstate, gcoords, gfree, couplers)
        gm = [m.getName() for m in gev._mus]
        gposes = np.array([[q[names.index(n)] if n in names else c.getDefaultValue() for n, c in zip(gnames, gcoords)]
                           for q in poses])
        gpairs = [(gm.index(meta["muscles"][i]), [gnames[j] for j in gfree].index(free_names[jj])) for i, jj in pairs]
        Lg, Rg = _opensim_values(gev, gposes, gpairs)
        Lg = Lg[:, [gm.index(n) for n in meta["muscles"]]]
        dL, dR = np.abs(Lp - Lg), np.abs(Rp_pairs - Rg)
        worst = np.unravel_index(np.argmax(dL), dL.shape)[1]
        meta["fit_vs_geometric"] = dict(poses=int(len(poses)), max_length_m=float(dL.max()),
                                        rms_length_m=float(np.sqrt(np.mean(dL ** 2))),
                                        max_moment_arm_m=float(dR.max(initial=0.0)),
                                        rms_moment_arm_m=float(np.sqrt(np.mean(dR ** 2))) if dR.size else 0.0,
                                        worst_length_muscle=meta["muscles"][worst])
    return meta


def spanning_from_meta(meta: dict, free_names: list[str]) -> Spanning:
    s = meta["spanning"]
    return Spanning(coords=[[free_names.index(n) for n in cs] for cs in s["coords"]], method=list(s["method"]),
                    added_numerically=[tuple(x) for x in s.get("added_numerically", [])],
                    max_velocity_vs_cma_m=float(s.get("max_velocity_vs_cma_m", 0.0)))
