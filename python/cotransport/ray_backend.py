"""Trials, sweeps and comparisons on a Ray cluster (``backend="ray"`` of ``cotransport.trials``,
``sweep`` and ``compare``): the work cut into chunks of points, each chunk one Ray task that
runs its points side by side in one world (``cotransport::run::batch``) and returns its rows;
the driver joins the rows into the same files, and so the same DataFrame, row for row, as the
local backend.

- **trials**: a chunk is a run of trial indices (``_core.trial_chunk``: each trial's summary
  and sampled load, exact); ``_core.trials_join`` computes ``trials.csv`` and ``summary.json``
  from all of them, in trial order.
- **sweep**: a chunk is a shard ``I/N`` of the grid (``cotransport sweep --shard I/N``: the
  points ``p mod N = I - 1``); the shards' ``sweep.csv`` and ``sweep.json`` come back as text
  and are joined by ``cotransport merge`` (``_core.merge``).
- **compare**: a chunk is one controller's trials: a Rust law's (``_core.compare_rows``) or a
  Python law's (run in the worker, so the law must pickle: a module-level function, a
  closure, ``policy_law``'s object), its summaries returned exact (``summary_bytes``);
  ``_core.compare_table`` writes ``compare.csv``.

The per-run folders (a trial's, a controller's ``load.csv``...) are not written on this
backend: the workers may be other machines. A worker that dies (killed, out of memory, its
node lost) has its task retried by Ray (``max_retries``), and the points of a chunk are
deterministic, so the result is the same. Ray is not imported until a function here runs;
``ray.init`` is called (a local cluster of this machine's cores) unless the caller has
connected already (``ray.init(address="auto")`` on a cluster).
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

#: Times Ray runs a chunk again after its worker died.
MAX_RETRIES = 3


def _ray():
    try:
        import ray
    except ImportError as e:  # pragma: no cover - the message is the point
        raise ImportError("backend=\"ray\" needs Ray: pip install 'ray==2.61.0'") from e
    if not ray.is_initialized():
        ray.init()
    return ray


def _remote(ray, f):
    return ray.remote(num_cpus=1, max_retries=MAX_RETRIES, retry_exceptions=False)(f)


def _get(ray, refs):
    """``ray.get(refs)``, an exception a task raised raised as itself (the one-line error the
    local backend gives), not wrapped in Ray's multi-line ``RayTaskError``."""
    try:
        return ray.get(refs)
    except ray.exceptions.RayTaskError as e:
        cause = getattr(e, "cause", None)
        if isinstance(cause, Exception):
            raise cause from None
        raise


def default_chunks(ray) -> int:
    """One chunk per CPU of the cluster, at least 1."""
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def _scene(ron: str):
    from . import Scene

    return Scene.from_str(ron, "<a Ray task's scene>")


# The tasks: module-level functions, so that a worker imports them by name.

def trial_chunk_task(ron: str, count: int, ks: list, steps, seed) -> bytes:
    from . import _core

    return _core.trial_chunk(_scene(ron)._inner, count, ks, steps, seed)


def sweep_shard_task(ron: str, sets: list, steps, shard: tuple) -> dict:
    from . import _core

    folder = Path(tempfile.mkdtemp(prefix="cotransport-shard-"))
    try:
        _core.sweep(_scene(ron)._inner, sets, str(folder / "part"), steps, 1, shard)
        return {name: (folder / "part" / name).read_text() for name in ("sweep.json", "sweep.csv")}
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def compare_rust_task(ron: str, key: str, trials: int, steps) -> tuple:
    from . import _core

    (row,) = _core.compare_rows(_scene(ron)._inner, [key], None, trials, steps, 1)
    return row


def compare_python_task(ron: str, name: str, law, trials: int, steps) -> tuple:
    from . import python_law_row

    return python_law_row(_scene(ron), name, law, trials, steps, None)


# The drivers.

def trials(scene, count: int, folder: Path, steps, seed, chunks) -> str:
    from . import _core

    ray = _ray()
    chunks = min(count, chunks or default_chunks(ray))
    task = _remote(ray, trial_chunk_task)
    ron = scene.to_ron()
    # Contiguous runs of trials, as the local backend gives its threads.
    shares = [list(range(c * count // chunks, (c + 1) * count // chunks)) for c in range(chunks)]
    parts = _get(ray, [task.remote(ron, count, ks, steps, seed) for ks in shares if ks])
    return _core.trials_join(scene._inner, count, parts, str(folder), seed)


def sweep(scene, sets: list, folder: Path, steps, chunks) -> Path:
    from . import _core

    ray = _ray()
    chunks = chunks or default_chunks(ray)
    task = _remote(ray, sweep_shard_task)
    ron = scene.to_ron()
    parts = _get(ray, [task.remote(ron, sets, steps, (i + 1, chunks)) for i in range(chunks)])
    staging = Path(tempfile.mkdtemp(prefix="cotransport-shards-"))
    try:
        dirs = []
        for i, files in enumerate(parts):
            d = staging / f"part_{i + 1}"
            d.mkdir()
            for name, text in files.items():
                (d / name).write_text(text)
            dirs.append(str(d))
        _core.merge(dirs, str(folder))
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return folder / "sweep.csv"


def check_laws(entries: list) -> None:
    """Every Python law of ``entries`` pickles (it goes to a worker), or a one-line ValueError
    naming it, before anything runs or is written."""
    ray = _ray()  # Ray's own cloudpickle; without Ray, the line that says how to install it

    for name, law in entries:
        if not isinstance(law, str):
            try:
                ray.cloudpickle.dumps(law)
            except Exception as e:
                raise ValueError(f"compare: the law {name!r} does not pickle, so it cannot go to a Ray worker "
                                 f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})") from None


def compare(scene, entries: list, trials: int, steps) -> list:
    """The rows of ``entries`` (``(name, key)`` for a Rust law, ``(name, law)`` for a Python
    one), one task each, in their order."""
    from . import _law_gains

    ray = _ray()
    check_laws(entries)
    rust, python = _remote(ray, compare_rust_task), _remote(ray, compare_python_task)
    ron = scene.to_ron()
    refs = [
        rust.remote(ron, law, trials, steps) if isinstance(law, str) else python.remote(ron, name, law, trials, steps)
        for name, law in entries
    ]
    rows = [tuple(row) for row in _get(ray, refs)]
    # A Python law's gains as the driver's copy gives them (the worker's is an unpickled copy).
    return [row if isinstance(law, str) else (row[0], _law_gains(law), *row[2:]) for (_, law), row in zip(entries, rows)]
