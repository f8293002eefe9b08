"""A batch's results folder: append-only ``trials.jsonl`` (fsynced per trial) and ``batch.json`` provenance.

Layout of ``DIR``:

- ``trials.jsonl``: one ``TrialResult.to_json()`` line per finished trial, in completion order.
  Each line is written with one ``write``, flushed and ``fsync``-ed before the next trial is
  counted as done, so a kill loses at most the line being written. On open, a last line without
  its newline or that does not parse is such a half-written line: it is cut off (and logged).
  A bad line anywhere else is corruption and an error.
- ``batch.json``: written once, when the folder is created: the batch (name, root seed, digest,
  poses, planners, grid), every resolved scenario by digest, the project's version and git
  commit, Python and package versions, the host and the command line.
- ``batch.toml``: the batch file's text as it was.
- ``scenarios/LABEL.toml``: every resolved scenario (derived seed, grid values applied) as a
  scenario file, so ``quickgrasp-sim run scenarios/LABEL.toml --trial T`` re-runs one trial.

- ``.lock``: a batch's store holds an exclusive ``flock`` on it (``ResultStore(lock=True)``), so a second
  batch on the same folder is refused instead of running every trial again. A read-only store (a report) takes no
  lock, writes nothing and skips a half-written last line instead of cutting it off.

Within a batch only the process that owns the store writes to it (workers hand results back).
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import logging
import os
import platform
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

from sim.errors import SimError
from sim.trials.result import TrialResult

__all__ = [
    "StoreError",
    "ResultStore",
    "provenance",
    "scenario_toml",
    "TRIALS_FILE",
    "META_FILE",
    "SOURCE_FILE",
    "SCENARIO_DIR",
]

log = logging.getLogger(__name__)

TRIALS_FILE = "trials.jsonl"
META_FILE = "batch.json"
#: Held (flock) by the one batch writing to the folder.
LOCK_FILE = ".lock"
SOURCE_FILE = "batch.toml"
SCENARIO_DIR = "scenarios"
# Packages whose versions change results or timings (a trial never imports Open3D: not listed).
_PACKAGES = (
    "quickgrasp",
    "numpy",
    "scipy",
    "mujoco",
    "mink",
    "daqp",
    "trimesh",
    "coacd",
    "manifold3d",
    "matplotlib",
    "ray",
)


class StoreError(SimError):
    """A results folder is corrupt or belongs to a different batch."""


def _git(*args: str) -> str | None:
    root = Path(__file__).resolve().parents[2]
    try:
        out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def provenance() -> dict[str, Any]:
    """Project version, git commit (and whether the tree had local changes), Python, packages, host."""
    from importlib.metadata import PackageNotFoundError, version

    import quickgrasp

    packages = {}
    for name in _PACKAGES:
        try:
            packages[name] = version(name)
        except PackageNotFoundError:
            continue
    status = _git("status", "--porcelain", "--untracked-files=no")
    return {
        "quickgrasp_version": quickgrasp.__version__,
        "git_commit": _git("rev-parse", "HEAD"),
        "git_dirty": None if status is None else bool(status),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "host": platform.node(),
        "cpus": os.cpu_count(),
        "packages": packages,
    }


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value


class ResultStore:
    """The results of one batch in folder ``root``: read what is there, append new trials.

    Args:
        root: the folder (created unless ``read_only``).
        read_only: read only (a report): no lock, nothing written, a half-written last line skipped.
        lock: hold the folder's lock (one writer at a time) from before it is read until ``close``.

    Raises:
        StoreError: a complete line of ``trials.jsonl`` is not a TrialResult.
    """

    def __init__(self, root: str | Path, *, read_only: bool = False, lock: bool = False) -> None:
        self.root = Path(root)
        self.read_only = read_only
        self.path = self.root / TRIALS_FILE
        self._results: list[TrialResult] = []
        self._keys: set[tuple[str, str, int, int]] = set()
        self.discarded = 0  # bytes of a half-written last line cut off on open (skipped when read-only)
        self._fh: BinaryIO | None = None
        self._lock: BinaryIO | None = None
        if not read_only:
            try:
                self.root.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise StoreError(f"cannot make the results folder {self.root}: {exc.strerror or exc}") from None
            if lock:  # before reading: a half-written line may be the other writer's, still being written
                self._take_lock()
        self._load()

    def _take_lock(self) -> None:
        """Be the folder's one writer until ``close``: a second batch on the same folder would run
        every trial again.

        Raises:
            StoreError: another process holds the lock, or the folder takes no lock file.
        """
        import fcntl

        try:
            fh = open(self.root / LOCK_FILE, "ab")  # noqa: SIM115 (held until close(); closing releases the lock)
        except OSError as exc:
            raise StoreError(f"cannot write into the results folder {self.root}: {exc.strerror or exc}") from None
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.close()
            raise StoreError(
                f"another batch is writing to {self.root} now; wait for it to end (or stop it) "
                "and rerun to resume, or choose another --out"
            ) from None
        self._lock = fh

    # -- reading -------------------------------------------------------------------------------
    def _load(self) -> None:
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        good = 0  # bytes up to the end of the last good line
        lines = data.split(b"\n")
        for i, raw in enumerate(lines):
            last = i == len(lines) - 1  # the piece after the final newline ("" when the file is whole)
            if last and not raw:
                break
            try:
                if last:
                    raise ValueError("no newline")
                result = TrialResult.from_json(raw.decode("utf-8"))
            except (ValueError, TypeError, SimError, UnicodeDecodeError) as exc:
                if last or (i == len(lines) - 2 and not lines[-1]):
                    self.discarded = len(data) - good
                    log.warning(
                        "%s: discarding a half-written last line (%d bytes): %s", self.path, self.discarded, exc
                    )
                    break
                raise StoreError(
                    f"{self.path}: line {i + 1} is not a trial result ({exc}); "
                    f"the file is corrupt, move it away to start over"
                ) from None
            good += len(raw) + 1
            self._add(result)
        if self.discarded and not self.read_only:
            with open(self.path, "r+b") as fh:
                fh.truncate(good)
                fh.flush()
                os.fsync(fh.fileno())

    def _add(self, result: TrialResult) -> None:
        if result.key in self._keys:
            log.warning("%s: trial %s appears twice; keeping the first", self.path, result.key)
            return
        self._keys.add(result.key)
        self._results.append(result)

    @property
    def results(self) -> list[TrialResult]:
        """Every finished trial, in the order they were written (first copy of a key only)."""
        return list(self._results)

    def __len__(self) -> int:
        return len(self._results)

    def __iter__(self) -> Iterator[TrialResult]:
        return iter(list(self._results))

    def __contains__(self, key: object) -> bool:
        return key in self._keys

    @property
    def keys(self) -> frozenset[tuple[str, str, int, int]]:
        return frozenset(self._keys)

    # -- writing -------------------------------------------------------------------------------
    def append(self, result: TrialResult) -> None:
        """Write one result as a line, flush and fsync it. A key already stored is ignored."""
        if self.read_only:
            raise StoreError(f"{self.path} was opened read-only (a report); trials are appended by `batch`")
        if result.key in self._keys:
            log.warning("trial %s is already stored; not writing it again", result.key)
            return
        if self._fh is None:
            self._fh = open(self.path, "ab")  # noqa: SIM115 (kept open across appends; closed by close())
        self._fh.write((result.to_json() + "\n").encode("utf-8"))
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._add(result)

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        if self._lock is not None:
            self._lock.close()  # releases the flock
            self._lock = None

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- provenance ----------------------------------------------------------------------------
    @property
    def meta(self) -> dict[str, Any] | None:
        """``batch.json`` as a dict, or None before ``write_meta``."""
        path = self.root / META_FILE
        if not path.is_file():
            return None
        try:
            meta = json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise StoreError(
                f"{path} is not valid JSON ({exc}); it is written once, when the folder is made: "
                "move the folder away to start over"
            ) from None
        if not isinstance(meta, dict):
            raise StoreError(f"{path} holds {type(meta).__name__}, not the batch's record; move the folder away")
        return meta

    def write_meta(self, batch: Any, *, command: list[str] | None = None) -> dict[str, Any]:
        """Write ``batch.json`` (and ``batch.toml``) once; on a rerun check it is the same batch.

        Args:
            batch: the ``sim.trials.batch.Batch``.
            command: the command line that started the batch (default ``sys.argv``).

        Raises:
            StoreError: the folder holds another batch (different digest): choose another --out.
        """
        from sim.trials.batch import batch_digest, expand

        digest = batch_digest(batch)
        existing = self.meta
        if existing is not None:
            if existing.get("batch", {}).get("digest") != digest:
                raise StoreError(
                    f"{self.root} holds results of another batch ({existing.get('batch', {}).get('name')!r}, "
                    f"digest {existing.get('batch', {}).get('digest')}, this one {digest}); choose another --out"
                )
            return existing
        if self._results:
            raise StoreError(f"{self.root} has {TRIALS_FILE} but no {META_FILE}; choose another --out")
        scenarios: dict[str, dict[str, Any]] = {}
        used: set[str] = set()
        (self.root / SCENARIO_DIR).mkdir(exist_ok=True)
        for unit in expand(batch):
            if unit.digest in scenarios:
                continue
            stem = "".join(c if c.isalnum() or c in "-_." else "_" for c in unit.label)
            if stem in used:
                stem = f"{stem}-{unit.digest[:8]}"
            used.add(stem)
            rel = f"{SCENARIO_DIR}/{stem}.toml"
            _atomic_write(
                self.root / rel,
                scenario_toml(
                    unit.scenario,
                    comment=(
                        f"Resolved scenario of batch {batch.name!r}, object {unit.label!r}"
                        + (f", grid {unit.grid_label}" if unit.grid else "")
                        + f"; digest {unit.digest}."
                    ),
                ),
            )
            scenarios[unit.digest] = {
                "label": unit.label,
                "grid": dict(unit.grid),
                "file": rel,
                "scenario": _plain(unit.scenario),
            }
        meta = {
            "batch": {
                "name": batch.name,
                "description": batch.description,
                "digest": digest,
                "seed": batch.seed,
                "poses": batch.poses,
                "planners": list(batch.planners),
                "timeout_s": batch.timeout_s,
                "grid": {k: list(v) for k, v in batch.grid},
                "objects": [e.label for e in batch.objects],
                "n_trials": batch.n_trials,
            },
            "scenarios": scenarios,
            "provenance": provenance(),
            "command": list(sys.argv if command is None else command),
            "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        }
        _atomic_write(self.root / META_FILE, json.dumps(meta, indent=1, allow_nan=False) + "\n")
        if batch.source:
            _atomic_write(self.root / SOURCE_FILE, batch.source)
        return meta


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a valid TOML basic string
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} to TOML")


def scenario_toml(scenario: Any, *, comment: str = "") -> str:
    """A scenario file that ``load_scenario`` reads back to ``scenario`` (same digest).

    Every field is written out (None fields are left to their defaults, which are None).
    """
    lines = [f"# {comment}"] if comment else []
    tables: list[tuple[str, Any]] = []
    for f in dataclasses.fields(scenario):
        value = getattr(scenario, f.name)
        if dataclasses.is_dataclass(value):
            tables.append((f.name, value))
        elif value is not None:
            lines.append(f"{f.name} = {_toml_value(value)}")
    while tables:
        name, obj = tables.pop(0)
        lines += ["", f"[{name}]"]
        nested = []
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if dataclasses.is_dataclass(value):
                nested.append((f"{name}.{f.name}", value))
            elif value is not None:
                lines.append(f"{f.name} = {_toml_value(value)}")
        tables[:0] = nested
    return "\n".join(lines) + "\n"


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
