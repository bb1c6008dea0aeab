"""A learned decentralized law for point-mass teams: a small MLP shared by every robot,
loaded from a ``.npz`` file (``assets/policies/learned.npz``, made by
``python/examples/train.py``; see ``docs/learned_policy.md``).

    import cotransport
    from cotransport.policy import policy_law
    law = policy_law("assets/policies/learned.npz")
    sim = cotransport.Simulation(cotransport.Scene.load("scenes/paper_point_mass.ron"), controller=law)
    sim.run(20000)

The law reads, for each robot, only its own row of the ``(N, 5)`` float64 array a Python
law gets (``vx, vy`` its velocity, m/s; ``heading``, rad, unused; ``v_des``, m/s, and
``phi``, rad, the target). It turns the robot's velocity into the target frame, giving the
paper's sliding variables ``s1 = v . e_phi - v_des`` and ``s2 = v . e_phi^perp`` (17)-(18)
(m/s), divides them by ``speed_scale`` (m/s) and feeds them to ``features -> hidden tanh ->
2 tanh``. The hidden layer is taken relative to its value at ``s1 = s2 = 0``, so that with
the output bias ``b2 = 0`` (as ``train.py`` keeps it) the force vanishes on the sliding
manifold. The output is multiplied by ``force_scale`` (N) and turned back by ``phi`` into
the world frame: an ``(N, 2)`` array of forces, N, that the Rust side clamps to each robot's
``max_force``. Every operation is elementwise over rows (no matrix product, no reduction
across rows), so robot ``i``'s command depends on row ``i`` alone, bit for bit, whatever the
other rows and whatever N.

The callable is a plain object holding numpy arrays and floats: it pickles (``pickle``,
``cloudpickle``), so it can be shipped to Ray workers.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

__all__ = ["policy_law", "PolicyLaw", "forces", "REQUIRED_ARRAYS", "FEATURES"]

#: The arrays a policy file must hold (more, such as the metadata, are allowed).
REQUIRED_ARRAYS = ("W1", "b1", "W2", "b2", "speed_scale", "force_scale", "kind")

#: The feature sets this module can compute, by the name a file's ``features`` array gives.
FEATURES = {
    "s1,s2": 2,  # the sliding variables (17)-(18), divided by speed_scale
}


def _sliding_features(obs: np.ndarray, speed_scale: float):
    """``(x, c, s)``: the features, a list of ``(N,)`` arrays, and ``cos(phi)``, ``sin(phi)``."""
    vx, vy, v_des, phi = obs[..., 0], obs[..., 1], obs[..., 3], obs[..., 4]
    c, s = np.cos(phi), np.sin(phi)
    s1 = (c * vx + s * vy) - v_des  # m/s, along the target (17)
    s2 = (c * vy - s * vx)  # m/s, across it (18)
    return [s1 / speed_scale, s2 / speed_scale], c, s


def forces(obs, W1, b1, W2, b2, speed_scale: float, force_scale: float) -> np.ndarray:
    """The law's world-frame forces (N) for rows ``obs`` (``(..., 5)``). ``W1`` is
    ``(..., F, H)``, ``b1`` ``(..., H)``, ``W2`` ``(..., H, 2)``, ``b2`` ``(..., 2)``: without
    leading axes, one policy for every row; with a leading axis ``E`` (and ``obs`` of shape
    ``(E, N, 5)``), policy ``e`` for the rows of environment ``e`` (as ``train.py`` evaluates a
    population). A row's sums run over its own features and hidden units only (the hidden
    layer's as a reduction along the last, contiguous axis of length H), so its result does
    not depend on the other rows."""
    obs = np.asarray(obs, dtype=np.float64)
    x, c, s = _sliding_features(obs, speed_scale)
    batched = np.ndim(W1) == 3
    if batched:  # policy e for the rows obs[e]: (E, 1, ...) against (E, N)
        W1, b1, W2, b2 = W1[:, None], b1[:, None], W2[:, None], b2[:, None]
    W2 = np.ascontiguousarray(np.swapaxes(W2, -1, -2))  # (..., 2, H)
    acc = b1 + x[0][..., None] * W1[..., 0, :]
    for f in range(1, len(x)):
        acc = acc + x[f][..., None] * W1[..., f, :]
    # The hidden layer relative to its value on the manifold (s1 = s2 = 0): with b2 = 0 the
    # force is exactly 0 there, as a load at the target velocity (no drag) needs none.
    h = np.tanh(acc) - np.tanh(b1)  # (..., H), contiguous: each output is a sum along its last axis
    out = [np.add.reduce(h * W2[..., o, :], axis=-1) + b2[..., o] for o in (0, 1)]
    u1, u2 = np.tanh(out[0]) * force_scale, np.tanh(out[1]) * force_scale  # N, target frame
    return np.stack([c * u1 - s * u2, s * u1 + c * u2], axis=-1)


class PolicyLaw:
    """A learned law as a callable: ``law(obs)`` maps ``(N, 5)`` rows to ``(N, 2)`` forces (N).
    Its attributes: the weights ``W1 (F, H)``, ``b1 (H,)``, ``W2 (H, 2)``, ``b2 (2,)`` (see
    ``forces``), the
    ``speed_scale`` (m/s) and ``force_scale`` (N), the ``features`` and ``kind`` names, the
    file's ``path`` and its ``metadata`` (the other arrays of the file: command, seed,
    iterations, objective, ...)."""

    def __init__(self, W1, b1, W2, b2, speed_scale: float, force_scale: float, features: str = "s1,s2",
                 kind: str = "point_mass", path: str = "<arrays>", metadata: dict | None = None):
        self.W1 = np.array(W1, dtype=np.float64)
        self.b1 = np.array(b1, dtype=np.float64)
        self.W2 = np.array(W2, dtype=np.float64)
        self.b2 = np.array(b2, dtype=np.float64)
        self.speed_scale = float(speed_scale)
        self.force_scale = float(force_scale)
        self.features = str(features)
        self.kind = str(kind)
        self.path = str(path)
        self.metadata = dict(metadata or {})
        problem = self._problem()
        if problem:
            raise ValueError(f"{self.path}: malformed policy: {problem}")

    def _problem(self) -> str | None:
        if self.kind != "point_mass":
            return f"kind is {self.kind!r}; this law drives point-mass teams only ('point_mass')"
        if self.features not in FEATURES:
            return f"features {self.features!r} unknown (known: {', '.join(FEATURES)})"
        f = FEATURES[self.features]
        if self.W1.ndim != 2 or self.W1.shape[0] != f or self.W1.shape[1] < 1:
            return f"W1 has shape {self.W1.shape}, expected ({f}, H) for features {self.features!r}"
        h = self.W1.shape[1]
        for name, shape in (("b1", (h,)), ("W2", (h, 2)), ("b2", (2,))):
            if getattr(self, name).shape != shape:
                return f"{name} has shape {getattr(self, name).shape}, expected {shape}"
        for name in ("W1", "b1", "W2", "b2", "speed_scale", "force_scale"):
            if not np.all(np.isfinite(getattr(self, name))):
                return f"{name} is not finite"
        if not (self.speed_scale > 0 and self.force_scale > 0):
            return f"speed_scale ({self.speed_scale}) and force_scale ({self.force_scale}) must be > 0"
        return None

    def __call__(self, obs) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim != 2 or obs.shape[1] != 5:
            raise ValueError(f"policy_law: rows of shape (N, 5) expected, got {obs.shape}")
        return forces(obs, self.W1, self.b1, self.W2, self.b2, self.speed_scale, self.force_scale)

    @property
    def gains(self) -> str:
        """The law in one line, for ``compare.csv``'s gains column: its file's name and its
        form (no path, so a comparison's table is the same wherever the file lies)."""
        return (f"policy {Path(self.path).name}: {self.features} / {self.speed_scale:g} m/s -> "
                f"{self.W1.shape[1]} tanh -> 2 tanh x {self.force_scale:g} N")

    def __repr__(self) -> str:
        return (f"PolicyLaw({self.path!r}: {self.features} / {self.speed_scale:g} m/s -> "
                f"{self.W1.shape[1]} tanh -> 2 tanh x {self.force_scale:g} N)")


def _scalar(value, name: str, path: str):
    a = np.asarray(value)
    if a.size != 1:
        raise ValueError(f"{path}: malformed policy: {name} should hold one value, has shape {a.shape}")
    return a.reshape(()).item()


def policy_law(path) -> PolicyLaw:
    """The learned law stored at ``path`` (a ``.npz`` of ``train.py``) as a picklable
    callable, for ``cotransport.Simulation(scene, controller=law)``, for an environment's
    actions (``law(obs)`` on each team's ``(N, 5)`` rows) or for a comparison. A missing or
    malformed file raises a one-line ValueError naming the path and what is wrong."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: a folder, not a policy file" if p.is_dir() else f"{p}: no such policy file")
    try:
        data = np.load(p, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError(f"a single {type(data).__name__}, not an archive of named arrays")
        with data:
            arrays = {k: data[k] for k in data.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as err:
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(f"{p}: not a policy .npz file ({reason})") from None
    if not arrays:
        raise ValueError(f"{p}: malformed policy: the file holds no arrays")
    missing = [k for k in REQUIRED_ARRAYS if k not in arrays]
    if missing:
        raise ValueError(f"{p}: malformed policy: missing array(s) {', '.join(missing)}")
    try:
        kind = str(_scalar(arrays["kind"], "kind", str(p)))
        features = str(_scalar(arrays["features"], "features", str(p))) if "features" in arrays else "s1,s2"
        speed_scale = float(_scalar(arrays["speed_scale"], "speed_scale", str(p)))
        force_scale = float(_scalar(arrays["force_scale"], "force_scale", str(p)))
        weights = [np.asarray(arrays[k]) for k in ("W1", "b1", "W2", "b2")]
        for k, w in zip(("W1", "b1", "W2", "b2"), weights):
            if not (np.issubdtype(w.dtype, np.floating) or np.issubdtype(w.dtype, np.integer)):
                raise ValueError(f"{p}: malformed policy: {k} is not numeric (dtype {w.dtype})")
    except (TypeError, ValueError) as err:
        if str(err).startswith(str(p)):
            raise
        raise ValueError(f"{p}: malformed policy: {str(err).splitlines()[0]}") from None
    metadata = {k: (v.item() if v.ndim == 0 else v) for k, v in arrays.items()
                if k not in ("W1", "b1", "W2", "b2")}
    return PolicyLaw(*weights, speed_scale=speed_scale, force_scale=force_scale, features=features,
                     kind=kind, path=str(p), metadata=metadata)
