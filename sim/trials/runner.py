"""Run a batch's trials on local worker processes or as Ray tasks, into a ``ResultStore``; resumable.

Every unit whose key is already in the store is skipped, so rerunning the same batch into the
same folder resumes it. Workers are long-lived processes (``spawn``: no MuJoCo/OpenGL state is
forked), each running one trial at a time, so per-process caches (compiled scenes, hulls) serve
every later trial of the same object. The parent alone writes the store. A trial that raises is
recorded as ``FailureReason.ERROR`` (its traceback's last line in ``detail``), one that runs past
the time limit as ``TIMEOUT`` (its worker is killed and replaced), one whose worker dies as
``CRASHED`` (the worker is replaced); the batch goes on. Ctrl-C stops the workers and returns,
with every finished trial already on disk.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import logging
import math
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, TextIO

from sim.errors import SimError
from sim.trials.batch import Batch, TrialUnit, expand
from sim.trials.result import FailureReason, TrialResult
from sim.trials.store import ResultStore

__all__ = [
    "BACKENDS",
    "TrialFn",
    "BatchSummary",
    "Progress",
    "run_batch",
    "failure_result",
    "video_path",
    "picture_path",
    "PICTURES",
    "RUNNER_FAILURES",
    "worker_threads",
]

log = logging.getLogger(__name__)

BACKENDS: tuple[str, ...] = ("local", "ray")
#: The results folder's sub-folder of grasp pictures (``picture_path``).
PICTURES = "pictures"
#: Failures of the testbed, not of the grasp: the runner records them for a trial that gave no result.
RUNNER_FAILURES = (FailureReason.ERROR, FailureReason.TIMEOUT, FailureReason.CRASHED)
TrialFn = Callable[..., TrialResult]


class _OnResult(Protocol):
    """Receives each finished trial with its wall time and, when the worker measured it, its CPU time [s]."""

    def __call__(self, unit: TrialUnit, result: TrialResult, wall_s: float, cpu_s: float | None = None) -> None: ...


# How often the parent wakes to check time limits when nothing else happens [s].
_POLL_S = 0.5
# A new worker must start its first trial within this long (imports, on a loaded machine) [s].
_STARTUP_S = 120.0
# Workers that die (or hang) before starting a trial this many times in a row stop the batch: the
# cause is the environment (an import error, an unguarded main module), not any trial.
_STARTUP_FAILURES = 3


@dataclass
class BatchSummary:
    """What one ``run_batch`` call did.

    total: units in the batch; skipped: already in the store; ran: finished now;
    failures: count per failure reason (of those run now; "ok" for successes);
    interrupted: stopped by Ctrl-C; wall_s: wall time of the call [s].
    """

    total: int
    skipped: int
    ran: int = 0
    failures: dict[str, int] = field(default_factory=dict)
    interrupted: bool = False
    wall_s: float = 0.0

    @property
    def remaining(self) -> int:
        return self.total - self.skipped - self.ran


def _default_trial_fn() -> TrialFn:
    from sim.trials.trial import run_batch_trial

    return run_batch_trial


def failure_result(unit: TrialUnit, reason: FailureReason, detail: str) -> TrialResult:
    """The result recorded for a unit whose trial produced none (it raised, timed out or crashed)."""
    s = unit.scenario
    return TrialResult(
        scenario=s.name,
        seed=s.seed,
        trial=unit.trial,
        planner=unit.planner,
        object=s.object.name,
        lifted=False,
        failure=reason,
        detail=detail,
        scenario_digest=unit.digest,
        completion=s.completion.method,
        oracle=s.completion.method == "oracle",
    )


def video_path(root: Path, unit: TrialUnit, video_every: int) -> Path | None:
    """Where unit's video goes when ``video_every`` selects it (every K-th unit of the expansion)."""
    if video_every <= 0 or unit.index % video_every:
        return None
    return root / "videos" / f"{_unit_stem(unit)}.mp4"


def picture_path(root: Path, unit: TrialUnit) -> Path:
    """Where unit's grasp picture goes (``sim.trials.grasp_figure``; the default trial function draws it only
    for a trial that does not lift and hold)."""
    return root / PICTURES / f"{_unit_stem(unit)}.png"


def _unit_stem(unit: TrialUnit) -> str:
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in unit.label)
    return f"{unit.index:05d}_{safe}_{unit.planner}_pose{unit.pose}"


def _finish(unit: TrialUnit, result: TrialResult, wall_s: float, cpu_s: float | None = None) -> TrialResult:
    """``result`` checked against its unit, with the batch's bookkeeping in ``extra["batch"]``."""
    if not result.scenario_digest:
        result = dataclasses.replace(result, scenario_digest=unit.digest)
    if result.key != unit.key:
        return failure_result(
            unit, FailureReason.ERROR, f"the trial function returned trial {result.key}, not {unit.key}"
        )
    extra = dict(result.extra)
    extra["batch"] = {**unit.batch_info(), "wall_s": round(wall_s, 4)}
    if cpu_s is not None:  # CPU time of the worker process (all its threads) during the trial
        extra["batch"]["cpu_s"] = round(cpu_s, 4)
    return dataclasses.replace(result, extra=extra)


def _error_result(unit: TrialUnit, tb: str) -> TrialResult:
    """ERROR result of a trial that raised: the exception in ``detail``, the traceback in ``extra``."""
    log.warning("trial %d (%s, %s, pose %d) raised %s", unit.index, unit.label, unit.planner, unit.pose, _last_line(tb))
    result = failure_result(unit, FailureReason.ERROR, _last_line(tb))
    return dataclasses.replace(result, extra={"traceback": tb})


def _last_line(tb: str) -> str:
    lines = [ln for ln in tb.strip().splitlines() if ln.strip()]
    return lines[-1].strip() if lines else "unknown error"


def _duration(seconds: float) -> str:
    """H:MM:SS, with the days in front past a day (``3 d 04:05:06``): not wrapped at 24 h."""
    whole = int(seconds)
    days, rest = divmod(whole, 86400)
    clock = time.strftime("%H:%M:%S", time.gmtime(rest))
    return f"{days} d {clock}" if days else clock


class Progress:
    """Progress of a batch: a tqdm bar (rate, ETA) on a terminal, else one line every ``every`` trials.

    Args:
        total: units in the batch; done: already finished (a resume starts there).
        stream: where to write (default stderr); every: trials per line when not a terminal
            (default: about 20 lines per batch, at least every trial for small ones).
        name: the batch's name, printed first.
    """

    def __init__(
        self, total: int, done: int = 0, *, stream: TextIO | None = None, every: int | None = None, name: str = "batch"
    ) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.total, self.done, self.name = total, done, name
        self.start_done = done
        self.ok = 0
        self.failed = 0
        self.t0 = time.monotonic()
        isatty = getattr(self.stream, "isatty", None)
        self.bar = None
        if isatty is not None and isatty():
            from tqdm import tqdm

            self.bar = tqdm(
                total=total, initial=done, file=self.stream, unit="trial", desc=name, dynamic_ncols=True, smoothing=0.05
            )
        self.every = every if every is not None else max(1, (total - done) // 20)

    def __call__(self, result: TrialResult) -> None:
        self.done += 1
        if result.ok:
            self.ok += 1
        else:
            self.failed += 1
        if self.bar is not None:
            self.bar.set_postfix(ok=self.ok, failed=self.failed, refresh=False)
            self.bar.update(1)
            return
        ran = self.done - self.start_done
        if ran % self.every == 0 or self.done == self.total:
            elapsed = time.monotonic() - self.t0
            rate = ran / elapsed if elapsed > 0 else 0.0
            eta = (self.total - self.done) / rate if rate > 0 else math.inf
            eta_text = "?" if not math.isfinite(eta) else _duration(eta)
            print(
                f"{self.name}: {self.done}/{self.total} trials ({100 * self.done / max(self.total, 1):.0f} %), "
                f"{60 * rate:.1f} trials/min, ETA {eta_text}; {self.ok} ok, {self.failed} failed this run",
                file=self.stream,
                flush=True,
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_batch(
    batch: Batch | Sequence[TrialUnit],
    store: ResultStore,
    *,
    trial_fn: TrialFn | None = None,
    workers: int = 1,
    backend: str = "local",
    timeout_s: float | None = None,
    video_every: int = 0,
    pictures: bool = True,
    ray_address: str | None = None,
    progress: Callable[[TrialResult], None] | None = None,
    mp_context: str = "spawn",
) -> BatchSummary:
    """Run every unit of ``batch`` that ``store`` does not hold yet; append each result as it lands.

    Args:
        batch: a ``Batch`` (expanded here) or its units.
        store: the results folder; its finished keys are skipped.
        trial_fn: ``fn(scenario, trial, *, planner, video, picture) -> TrialResult``, picklable (a
            module-level function); default ``sim.trials.trial.run_batch_trial``, which draws the grasp
            picture of each trial that does not lift and hold into ``store.root/pictures`` (the result's
            ``extra["picture"]`` then names it, relative to the folder).
        workers: local worker processes (local backend) or CPUs of a Ray instance started here.
        backend: "local" or "ray".
        timeout_s: per-trial wall-time limit [s]; default the batch's ``timeout_s``.
        video_every: record a video of every K-th unit (0: none) under ``store.root/videos``.
        pictures: offer the trial function a picture path per unit (False: None, no pictures).
        ray_address: an existing Ray cluster ("auto", "ray://host:10001"); None starts a local one.
        progress: called with each new result (e.g. a ``Progress``).
        mp_context: multiprocessing start method of the local workers ("spawn" or "forkserver").

    Returns:
        A ``BatchSummary``; ``interrupted`` is true after Ctrl-C (finished trials are stored).
    """
    if backend not in BACKENDS:
        raise SimError(f"backend {backend!r} is unknown; allowed: {', '.join(BACKENDS)}")
    if workers < 1:
        raise SimError(f"workers must be >= 1, got {workers}")
    units = expand(batch) if isinstance(batch, Batch) else list(batch)
    if timeout_s is None:
        timeout_s = batch.timeout_s if isinstance(batch, Batch) else math.inf
    if not timeout_s > 0:
        raise SimError(f"timeout must be a positive number of seconds, got {timeout_s}")
    trial_fn = trial_fn or _default_trial_fn()
    todo = [u for u in units if u.key not in store]
    summary = BatchSummary(total=len(units), skipped=len(units) - len(todo))
    t0 = time.monotonic()

    def on_result(unit: TrialUnit, result: TrialResult, wall_s: float, cpu_s: float | None = None) -> None:
        result = _finish(unit, result, wall_s, cpu_s)
        picture = offered.get(unit.index)
        if picture is not None and result.failure in RUNNER_FAILURES:
            picture.unlink(missing_ok=True)  # not the trial's own outcome (it raised, timed out or crashed)
        elif picture is not None and picture.is_file():
            result = dataclasses.replace(result, extra={**result.extra, "picture": f"{PICTURES}/{picture.name}"})
        name = "ok" if result.ok else (result.failure.value if result.failure else "not_lifted")
        with _sigint_deferred():  # a Ctrl-C between the line on disk and its count would miscount the run
            store.append(result)
            summary.ran += 1
            summary.failures[name] = summary.failures.get(name, 0) + 1
        if progress is not None:
            progress(result)

    videos = {u.index: video_path(store.root, u, video_every) for u in todo}
    if any(v is not None for v in videos.values()):
        (store.root / "videos").mkdir(parents=True, exist_ok=True)
    offered: dict[int, Path | None] = {u.index: picture_path(store.root, u) for u in todo} if pictures else {}
    if offered:
        (store.root / PICTURES).mkdir(parents=True, exist_ok=True)
    for picture in filter(None, offered.values()):  # left by a trial that never stored its result: not this run's
        picture.unlink(missing_ok=True)
    if todo:
        log.info(
            "batch: %d trials to run (%d already stored), backend %s, %d workers",
            len(todo),
            summary.skipped,
            backend,
            workers,
        )
        run = _run_local if backend == "local" else _run_ray
        try:
            run(
                todo,
                trial_fn,
                workers=workers,
                timeout_s=timeout_s,
                videos=videos,
                pictures=offered,
                on_result=on_result,
                ray_address=ray_address,
                mp_context=mp_context,
            )
        except KeyboardInterrupt:
            summary.interrupted = True
            log.warning("batch interrupted: %d trials finished this run, %d left", summary.ran, summary.remaining)
    summary.wall_s = time.monotonic() - t0
    return summary


@contextlib.contextmanager
def _sigint_deferred() -> Any:
    """Hold a SIGINT that arrives inside the block until its end, then act on it as the handler in
    place would have (KeyboardInterrupt for Python's default). Outside the main thread, where no
    handler can be set, or where the handler was not set from Python (``signal.signal`` could not put
    it back), the block runs as it is."""
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGINT) is None:
        yield
        return
    caught: list[tuple[int, Any]] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append((signum, frame)))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught and callable(previous):
            previous(*caught[0])
        elif caught and previous == signal.SIG_DFL:
            os.kill(os.getpid(), signal.SIGINT)  # the default action, now that it is back


# -- local backend --------------------------------------------------------------------------------


def _set_parent_death_signal() -> None:
    """Linux: die with the parent (a SIGKILLed batch leaves no orphaned workers running trials)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _worker_main(conn: multiprocessing.connection.Connection, trial_fn: TrialFn, parent: int) -> None:
    """A worker: run trials sent by the parent until it sends None or goes away."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    _set_parent_death_signal()
    if os.getppid() != parent:
        return
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        index, scenario, trial, planner, video, picture = msg
        try:
            conn.send(("start", index))  # the time limit runs from here, not from the worker's start-up
        except (BrokenPipeError, OSError):
            return
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            result = trial_fn(scenario, trial, planner=planner, video=video, picture=picture)
            reply = ("ok", index, result.to_json(), time.perf_counter() - t0, time.process_time() - c0)
        except BaseException:  # noqa: BLE001 - any failure of one trial is recorded, not fatal
            reply = ("error", index, traceback.format_exc(), time.perf_counter() - t0, time.process_time() - c0)
        try:
            conn.send(reply)
        except (BrokenPipeError, OSError):
            return


# Thread pools a trial's libraries start (OpenMP in CoACD, BLAS, Mesa's llvmpipe renderer).
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "LP_NUM_THREADS")


def worker_threads(workers: int) -> int:
    """Threads per worker: the CPUs this process may use, shared out (at least 1)."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, cpus // workers)


def _worker_env(threads: int) -> dict[str, str]:
    """Thread caps for a worker's libraries; variables the user set are kept."""
    return {k: str(threads) for k in _THREAD_VARS if k not in os.environ}


class _Worker:
    def __init__(self, ctx: Any, trial_fn: TrialFn, env: dict[str, str] | None = None) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(
            target=_worker_main, args=(child, trial_fn, os.getpid()), daemon=True, name="quickgrasp-trial-worker"
        )
        # A spawned child starts from os.environ as it is now, so the caps apply before any library loads
        # (two workers each running a 2-thread renderer on 2 cores would only slow each other down).
        saved = {k: os.environ.get(k) for k in (env or {})}
        os.environ.update(env or {})
        try:
            self.proc.start()
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        child.close()
        self.unit: TrialUnit | None = None
        self.assigned = 0.0
        self.started: float | None = None  # when the worker began the trial (its "start" message)

    def assign(self, unit: TrialUnit, video: Path | None, picture: Path | None) -> None:
        self.unit = unit
        self.assigned = time.monotonic()
        self.started = None
        self.conn.send((unit.index, unit.scenario, unit.trial, unit.planner, video, picture))

    def kill(self) -> None:
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join(timeout=10)
        self.conn.close()

    def stop(self) -> None:
        with contextlib.suppress(BrokenPipeError, OSError):
            self.conn.send(None)
        self.proc.join(timeout=5)
        if self.proc.is_alive():
            self.kill()
        self.conn.close()


def _exit_text(code: int | None) -> str:
    if code is None:
        return "unknown exit"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


def _run_local(
    todo: list[TrialUnit],
    trial_fn: TrialFn,
    *,
    workers: int,
    timeout_s: float,
    videos: dict[int, Path | None],
    pictures: dict[int, Path | None],
    on_result: _OnResult,
    mp_context: str,
    **_: Any,
) -> None:
    ctx = multiprocessing.get_context(mp_context)
    pending = collections.deque(todo)
    env = _worker_env(worker_threads(workers))

    def spawn() -> _Worker:
        return _Worker(ctx, trial_fn, env)

    # One slot per worker; a slot whose worker died or was killed is refilled when work is left.
    pool: list[_Worker | None] = [spawn() for _ in range(min(workers, len(todo)))]
    startup_failures = 0
    try:
        while pending or any(w is not None and w.unit is not None for w in pool):
            for i in range(len(pool)):
                if pool[i] is None and pending:
                    pool[i] = spawn()
                w = pool[i]
                if w is not None and w.unit is None and pending:
                    unit = pending.popleft()
                    try:
                        w.assign(unit, videos.get(unit.index), pictures.get(unit.index))
                    except (BrokenPipeError, OSError):  # it died already: the death is recorded below
                        w.unit = unit
            live = [w for w in pool if w is not None]
            busy = [w for w in live if w.unit is not None]
            now = time.monotonic()
            wait = min([_POLL_S] + [max(0.0, w.started + timeout_s - now) for w in busy if w.started is not None])
            ready = set(
                multiprocessing.connection.wait([w.conn for w in busy] + [w.proc.sentinel for w in live], timeout=wait)
            )
            for i, w in enumerate(pool):
                if w is None:
                    continue
                if w.conn in ready and w.unit is not None:
                    try:
                        msg = w.conn.recv()
                    except (EOFError, OSError):
                        msg = None
                    if msg is not None and msg[0] == "start":
                        w.started = time.monotonic()
                        startup_failures = 0
                        continue
                    if msg is not None:
                        status, index, payload, wall, cpu = msg
                        unit, w.unit = w.unit, None
                        assert unit.index == index, (unit.index, index)
                        if status == "ok":
                            on_result(unit, TrialResult.from_json(payload), wall, cpu)
                        else:
                            on_result(unit, _error_result(unit, payload), wall, cpu)
                        continue
                if w.conn in ready or w.proc.sentinel in ready:
                    w.proc.join(timeout=5)
                    code = w.proc.exitcode
                    if w.unit is not None and w.started is None:  # died before the trial began: retry it
                        startup_failures += 1
                        log.warning(
                            "worker %d died (%s) before starting trial %d", w.proc.pid, _exit_text(code), w.unit.index
                        )
                        pending.appendleft(w.unit)
                        w.unit = None
                        if startup_failures >= _STARTUP_FAILURES:
                            raise SimError(
                                f"{startup_failures} worker processes in a row died ({_exit_text(code)}) before "
                                f"starting a trial; their stderr above says why (a script that runs a batch "
                                f'must guard its code with `if __name__ == "__main__":`)'
                            )
                    elif w.unit is not None and w.started is not None:
                        wall = time.monotonic() - w.started
                        log.warning("worker %d died (%s) running trial %d", w.proc.pid, _exit_text(code), w.unit.index)
                        on_result(
                            w.unit,
                            failure_result(
                                w.unit,
                                FailureReason.CRASHED,
                                f"the worker process died ({_exit_text(code)}) during the trial",
                            ),
                            wall,
                        )
                        w.unit = None
                    w.kill()
                    pool[i] = None
            now = time.monotonic()
            for i, w in enumerate(pool):
                if w is None or w.unit is None:
                    continue
                if w.started is not None and now - w.started > timeout_s:
                    result = failure_result(
                        w.unit, FailureReason.TIMEOUT, f"ran past the {timeout_s:g} s time limit; worker killed"
                    )
                elif w.started is None and now - w.assigned > _STARTUP_S:
                    raise SimError(
                        f"a worker process did not start its trial within {_STARTUP_S:g} s of "
                        f"being spawned; the machine is overloaded or the worker hangs on import"
                    )
                else:
                    continue
                unit, w.unit = w.unit, None
                w.kill()
                pool[i] = None
                on_result(unit, result, now - (w.started or w.assigned))
    finally:
        for w in pool:
            if w is None:
                continue
            if w.unit is not None:
                w.kill()
            else:
                w.stop()


# -- Ray backend ----------------------------------------------------------------------------------


def _ray_trial(
    trial_fn: TrialFn, scenario: Any, trial: int, planner: str, video: Path | None, picture: Path | None
) -> tuple:
    """The Ray task: the same trial function, its result as JSON (or the traceback)."""
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        result = trial_fn(scenario, trial, planner=planner, video=video, picture=picture)
        return ("ok", result.to_json(), time.perf_counter() - t0, time.process_time() - c0)
    except Exception:  # noqa: BLE001
        return ("error", traceback.format_exc(), time.perf_counter() - t0, time.process_time() - c0)


def _run_ray(
    todo: list[TrialUnit],
    trial_fn: TrialFn,
    *,
    workers: int,
    timeout_s: float,
    videos: dict[int, Path | None],
    pictures: dict[int, Path | None],
    on_result: _OnResult,
    ray_address: str | None,
    **_: Any,
) -> None:
    try:
        import ray
    except ImportError:
        raise SimError("the Ray backend needs ray: pip install 'quickgrasp[ray]' (or 'ray[default]>=2.9')") from None
    owned = False
    if not ray.is_initialized():
        if ray_address:
            ray.init(address=ray_address, include_dashboard=False, log_to_driver=False)
        else:
            # A private local instance; the dashboard stays off (and would bind to 127.0.0.1 only).
            ray.init(
                num_cpus=workers,
                include_dashboard=False,
                dashboard_host="127.0.0.1",
                log_to_driver=False,
                configure_logging=False,
                runtime_env={"env_vars": _worker_env(1)},
            )  # one CPU per task: one thread each
        owned = True
    try:
        slots = max(1, int(ray.cluster_resources().get("CPU", workers))) if ray_address else workers
        task = ray.remote(num_cpus=1, max_retries=0)(_ray_trial)
        fn_ref = ray.put(trial_fn)
        pending = collections.deque(todo)
        inflight: dict[Any, tuple[TrialUnit, float]] = {}
        try:
            while pending or inflight:
                # At most one task per CPU in flight, so a task starts when it is submitted and its
                # time limit can be measured from then.
                while pending and len(inflight) < slots:
                    unit = pending.popleft()
                    ref = task.remote(
                        fn_ref,
                        unit.scenario,
                        unit.trial,
                        unit.planner,
                        videos.get(unit.index),
                        pictures.get(unit.index),
                    )
                    inflight[ref] = (unit, time.monotonic())
                now = time.monotonic()
                wait = min([_POLL_S] + [max(0.0, t + timeout_s - now) for _, t in inflight.values()])
                done = ray.wait(list(inflight), num_returns=1, timeout=wait)[0]
                for ref in done:
                    unit, started = inflight.pop(ref)
                    try:
                        status, payload, wall, cpu = ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        wall = time.monotonic() - started
                        on_result(
                            unit,
                            failure_result(unit, FailureReason.CRASHED, f"the Ray task failed ({type(exc).__name__})"),
                            wall,
                        )
                        continue
                    if status == "ok":
                        on_result(unit, TrialResult.from_json(payload), wall, cpu)
                    else:
                        on_result(unit, _error_result(unit, payload), wall, cpu)
                now = time.monotonic()
                for ref, (unit, started) in list(inflight.items()):
                    if now - started > timeout_s:
                        ray.cancel(ref, force=True)
                        del inflight[ref]
                        on_result(
                            unit,
                            failure_result(
                                unit, FailureReason.TIMEOUT, f"ran past the {timeout_s:g} s time limit; task cancelled"
                            ),
                            now - started,
                        )
        finally:
            for ref in inflight:
                ray.cancel(ref, force=True)
    finally:
        if owned:
            ray.shutdown()
