"""Optuna study machinery shared by the searches: storage, resume, workers, progress.

Nothing here knows about drilling. A search is an optuna study whose trials are run by
:func:`run_trials` in an ask/tell loop:

* **Storage.** A study lives in an RDB storage: by default a SQLite file in the output directory
  (WAL journal, so a killed process never corrupts it), or a PostgreSQL server given as
  ``postgresql://user@host/db`` (rewritten to SQLAlchemy's ``postgresql+psycopg://``, psycopg 3).
* **Resume.** Every finished trial is committed when it is told, so re-running the same search
  counts the trials already done (:func:`n_done`) and runs only the rest; a run killed by SIGINT
  marks its trials in flight FAILED, a run killed by SIGKILL leaves them RUNNING until
  :func:`fail_orphans` finds that the process that owned them is gone.
* **Workers.** Several processes, on one or many machines, may call :func:`run_trials` on the
  same study; optuna's storage gives each trial a unique number. The problem that defines the
  objective is stored in the study's user attributes (:func:`open_study`, :func:`problem_of`), so
  a worker needs only the storage URL and the study name.
* **Sequential searches** (the simulation-in-the-loop ones, whose next batch depends on the
  last) store one trial per item of a batch (a probed mass, a phase) and run each batch with
  :func:`claim_or_read`: a batch already stored is read back, one that another worker is running
  is waited for, the rest is claimed under :func:`study_lock` (one worker per batch, so the
  batched simulator call is the same as without workers) and evaluated.
* **Runs.** A ``dfwopt solve --storage URL`` is a run (:func:`run_scope`): a record in the
  storage (``dfwopt-run-ID``: its state, owner and start) and an id that every study it works on
  is tagged with (the run rides in the storage URL its stages receive, :func:`with_run`), so that
  a worker can follow one run's successive studies (:func:`follow_run`) and
  :func:`storage_rows` can say which run a study belongs to (docs/guide/cli.md).
* **Checked early.** :func:`check_storage` opens a storage and reads it once, so that a wrong
  host, port, database or password is an input error before any stage runs.
* **Progress** goes to stderr (tqdm: trials done, best value, ETA), never to stdout.
"""
from __future__ import annotations

import contextlib
import dataclasses
import datetime
import hashlib
import json
import logging
import math
import os
import re
import secrets
import shlex
import signal
import socket
import sys
import threading
import time
import urllib.parse
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np
import optuna
import sqlalchemy
from optuna.trial import TrialState

__all__ = ["storage_url", "sqlite_url", "open_storage", "open_study", "problem_of", "n_done",
           "fail_orphans", "derived_seed", "run_trials", "quiet_optuna", "PROBLEM_ATTR",
           "hashed_study_name", "tpe_sampler", "nsga2_sampler", "masked_url", "require_pdc",
           "trial_target", "worker_id", "study_lock", "claim_or_read", "load_worker_study",
           "StorageError", "check_storage", "shown_url", "worker_hint", "with_run", "run_of",
           "Run", "RunRecord", "StudyRow", "run_scope", "run_record", "run_records",
           "run_studies", "storage_rows", "follow_run", "RUN_PREFIX", "RUNS_ATTR"]

PROBLEM_ATTR = "dfwopt_problem"
_WORKER_ATTR = "dfwopt_worker"
_DONE = (TrialState.COMPLETE, TrialState.PRUNED)
#: the study that records a run is named RUN_PREFIX + run id (it holds no trials)
RUN_PREFIX = "dfwopt-run-"
#: a study's user attribute listing the runs that worked on it, oldest first
RUNS_ATTR = "dfwopt_runs"
_RUN_RECORD_ATTR = "dfwopt_run_record"
_RUN_PARAM = "dfwopt_run"          #: the query parameter of a storage URL that names the run
_TARGET_ATTR = "dfwopt_target"     #: a study's target number of finished trials (its stage's)


def storage_url(url: str) -> str:
    """The SQLAlchemy URL of a user's storage URL.

    ``postgresql://`` and ``postgres://`` become ``postgresql+psycopg://`` (psycopg 3 is the
    installed driver); ``sqlite:///`` and URLs that already name a driver pass unchanged. The
    run a URL names (:func:`with_run`) is not part of it.

    Raises
    ------
    ValueError
        When ``url`` is not a string of a supported scheme.
    """
    if not isinstance(url, str) or "://" not in url:
        raise ValueError(f"storage: expected a URL such as sqlite:///path.db or "
                         f"postgresql://user@host/db, got {url!r}")
    url = _split_run(url)[0]
    scheme, rest = url.split("://", 1)
    if scheme in ("postgresql", "postgres"):
        return "postgresql+psycopg://" + rest
    if scheme.startswith("postgresql+") or scheme == "sqlite" or scheme.startswith("mysql"):
        return url
    raise ValueError(f"storage: unsupported scheme {scheme!r} in {url!r} "
                     "(use sqlite:/// or postgresql://)")


def sqlite_url(path: Path) -> str:
    """``sqlite:///`` URL of a database file (absolute, so that it is independent of the cwd)."""
    return f"sqlite:///{Path(path).resolve()}"


def _sqlite_pragmas(dbapi_connection, _record) -> None:
    # WAL: readers do not block the writer and a killed writer leaves a consistent file;
    # synchronous=NORMAL is durable against process death (not against power loss).
    cur = dbapi_connection.cursor()
    cur.execute("PRAGMA journal_mode=WAL")
    cur.execute("PRAGMA synchronous=NORMAL")
    cur.close()


class StorageError(ValueError):
    """A storage that cannot be opened or read; the message is the reason, fit to follow
    ``--storage: URL:`` (no password in it)."""


class _Storage(optuna.storages.RDBStorage):
    """An optuna RDB storage that knows the run its stages work for (``None``: no run)."""

    run: str | None = None


def _split_run(url: str) -> tuple[str, str | None]:
    """``(the URL without its run parameter, the run id or None)``, by text: every other
    character of the URL stays as the user wrote it."""
    m = re.search(rf"([?&]){_RUN_PARAM}=([^&#]*)", url)
    if m is None:
        return url, None
    before, after = url[:m.start()], url[m.end():]
    if m.group(1) == "?" and after.startswith("&"):
        after = "?" + after[1:]
    return before + after, urllib.parse.unquote(m.group(2))


def with_run(url: str, run_id: str) -> str:
    """``url`` naming run ``run_id``: a query parameter that :func:`open_storage` takes off (the
    database never sees it) and keeps on the storage object, so that the studies the run works
    on are tagged with it."""
    plain = _split_run(url)[0]
    return f"{plain}{'&' if '?' in plain else '?'}{_RUN_PARAM}={urllib.parse.quote(run_id)}"


def run_of(url: str | None) -> str | None:
    """The run id a storage URL names (:func:`with_run`), or None."""
    return None if url is None else _split_run(url)[1]


def open_storage(url: str) -> optuna.storages.RDBStorage:
    """An optuna RDB storage for ``url`` (see :func:`storage_url`), creating its tables.

    PostgreSQL connections give up after 10 s (libpq ``connect_timeout``) unless the URL sets
    its own. Raises :class:`StorageError` when the database cannot be reached or used.
    """
    sa_url = storage_url(url)
    run = run_of(url)
    try:
        if sa_url.startswith("sqlite"):
            db = sa_url.split("///", 1)[-1]
            if db and db != ":memory:":
                Path(db).parent.mkdir(parents=True, exist_ok=True)
            storage = _Storage(sa_url, engine_kwargs={"connect_args": {"timeout": 60}})
            sqlalchemy.event.listen(storage.engine, "connect", _sqlite_pragmas)
            storage.engine.dispose()  # so that every pooled connection gets the pragmas
        else:
            kw: dict = {"pool_pre_ping": True}
            if sa_url.startswith("postgresql") and \
                    "connect_timeout" not in sqlalchemy.engine.make_url(sa_url).query:
                kw["connect_args"] = {"connect_timeout": 10}
            storage = _Storage(sa_url, engine_kwargs=kw)
    except _STORAGE_ERRORS as exc:
        raise StorageError(_reason(exc)) from None
    storage.run = run
    return storage


_STORAGE_ERRORS = (sqlalchemy.exc.SQLAlchemyError, optuna.exceptions.StorageInternalError,
                   ImportError, OSError, RuntimeError)


def _reason(exc: BaseException) -> str:
    """One line from a driver's error: psycopg's own message (without SQLAlchemy's wrapping),
    its lines joined."""
    orig = getattr(exc, "orig", None) or exc
    text = str(orig).split("(Background on this error", 1)[0]
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return "; ".join(lines) or type(orig).__name__


def check_storage(url: str) -> optuna.storages.RDBStorage:
    """Open ``url`` and read its list of studies once: a wrong host, port, database, user or
    password, a missing driver or a file that cannot be written is a :class:`StorageError` here,
    before any work is done (its message is the reason; :func:`shown_url` gives the URL to print
    beside it). A URL that is not of a supported scheme is a ``ValueError`` of
    :func:`storage_url`. Returns the storage."""
    storage = open_storage(url)
    try:
        storage.get_all_studies()
    except _STORAGE_ERRORS as exc:
        raise StorageError(_reason(exc)) from None
    return storage


def shown_url(url: str | None) -> str:
    """A storage URL as the user wrote it, fit to print: a password (``user:PASSWORD@host`` or
    ``?password=``) shown as ``***``, no run parameter; ``"memory"`` for None."""
    if url is None:
        return "memory"
    text = _split_run(url)[0]
    text = re.sub(r"([?&]password=)[^&#]*", r"\1***", text)
    scheme, sep, rest = text.partition("://")
    if not sep:
        return text
    cut = min([i for i in (rest.find(c) for c in "/?#") if i >= 0] or [len(rest)])
    userinfo, at, host = rest[:cut].rpartition("@")
    if at and ":" in userinfo:
        rest = f"{userinfo.split(':', 1)[0]}:***@{host}{rest[cut:]}"
    return f"{scheme}://{rest}"


def _has_password(url: str) -> bool:
    """Whether :func:`shown_url` masks a password in ``url``."""
    return shown_url(url) != _split_run(url)[0]


def worker_hint(study: str, storage: str | None) -> str:
    """The command line that joins ``study`` in ``storage`` from another shell or machine, with
    the storage's real URL (password masked, quoted for a POSIX shell); when the storage URL
    names a run (:func:`with_run`), the command that follows every study of that run too.
    ``storage`` None: the study is in memory, which no worker can join."""
    if storage is None:
        return "the study is in memory (no worker can join it)"
    where = shlex.quote(shown_url(storage))
    text = f"more workers can join with: dfwopt worker {study} --storage {where}"
    run = run_of(storage)
    if run is not None:
        text += f" (or every search of run {run}: dfwopt worker --run {run} --storage {where})"
    if _has_password(storage):
        text += "; the password is not shown: give it in PGPASSWORD or ~/.pgpass"
    return text


def open_study(name: str, storage: optuna.storages.BaseStorage, *, directions: Sequence[str],
               sampler: optuna.samplers.BaseSampler | None = None,
               problem: Mapping | None = None) -> optuna.Study:
    """Create study ``name`` or load it to resume; store or check its problem definition.

    Parameters
    ----------
    name : str
        Study name.
    storage : optuna storage
        From :func:`open_storage`.
    directions : sequence of {"minimize", "maximize"}
        One per objective.
    sampler : optuna sampler, optional
        The sampler this process uses (samplers are not stored; each process brings its own).
    problem : mapping, optional
        JSON-able definition of the objective. A new study stores it; an existing study must
        hold the same one (a different problem under the same name is an error, never a
        silent mix of trials of two problems). ``None``: join an existing study as a worker.

    Raises
    ------
    ValueError
        Different problem or directions under the same name, or no such study when joining.
    """
    exists = name in {s.study_name for s in optuna.get_all_study_summaries(storage, False)}
    if not exists and problem is None:
        raise ValueError(f"study {name!r}: no such study in this storage (a worker joins a study "
                         "that `dfwopt solve --storage URL` created)")
    study = optuna.create_study(storage=storage, sampler=sampler, study_name=name,
                                directions=list(directions), load_if_exists=True)
    if [d.name.lower() for d in study.directions] != [d.lower() for d in directions]:
        raise ValueError(f"study {name!r}: stored directions {study.directions} differ from "
                         f"{list(directions)}")
    if problem is not None:
        plain = json.loads(json.dumps(problem))
        stored = study.user_attrs.get(PROBLEM_ATTR)
        if stored is None:
            study.set_user_attr(PROBLEM_ATTR, plain)
        elif stored != plain:
            raise ValueError(f"study {name!r} already holds a different problem; choose another "
                             "study name or output directory")
    return study


def problem_of(study: optuna.Study) -> dict:
    """The problem definition stored in a study by :func:`open_study`."""
    try:
        return study.user_attrs[PROBLEM_ATTR]
    except KeyError:
        raise ValueError(f"study {study.study_name!r} holds no dfwopt problem definition") from None


def n_done(study: optuna.Study) -> int:
    """Number of finished (complete or pruned) trials."""
    return len(study.get_trials(deepcopy=False, states=_DONE))


def worker_id() -> str:
    """``HOST:PID`` of this process, kept in the ``dfwopt_worker`` attribute of its trials."""
    return f"{socket.gethostname()}:{os.getpid()}"


_worker_id = worker_id


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def fail_orphans(study: optuna.Study) -> int:
    """Mark FAILED the RUNNING trials whose owning process on this host no longer exists.

    A process killed by SIGKILL cannot tell the storage; its trials in flight stay RUNNING.
    Trials owned by processes on other hosts are left alone. Returns how many were failed.
    """
    host = socket.gethostname()
    n = 0
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        owner = t.user_attrs.get(_WORKER_ATTR, "")
        h, _, pid = owner.rpartition(":")
        if h == host and pid.isdigit() and not _pid_alive(int(pid)) and int(pid) != os.getpid():
            study._storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
            n += 1
    return n


def derived_seed(seed: int, *salt: int) -> int:
    """A 32-bit sampler seed from the user's seed and the study's state (e.g. trials done).

    A resumed search must not replay the random start-up trials of the first run, so each
    (re)start seeds its sampler with ``(seed, trials done, ...)``: deterministic, but new.
    """
    return int(np.random.SeedSequence([int(seed), *map(int, salt)]).generate_state(1)[0])


@contextlib.contextmanager
def quiet_optuna():
    """Silence optuna's per-trial INFO logging and experimental warnings inside the block."""
    logger = logging.getLogger("optuna")
    level = logger.level
    logger.setLevel(logging.WARNING)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            yield
    finally:
        logger.setLevel(level)


class _Progress:
    """tqdm bar on stderr: trials done (of the target), the best feasible value named as what
    it is (``shown``: name, unit, format; e.g. ``best robust abscissa=-0.317 1/s``), ETA."""

    def __init__(self, study: optuna.Study, total: int | None, initial: int, desc: str,
                 enabled: bool, shown: tuple[str, str, str] | None = None):
        self.study = study
        self.name, self.unit, self.format = shown or ("best objective", "", ".4g")
        self.bar = None
        if enabled:
            from tqdm.auto import tqdm
            self.bar = tqdm(total=total, initial=initial, desc=desc, unit="trial", file=sys.stderr,
                            dynamic_ncols=True, leave=False, mininterval=0.5)
        self.best = math.inf

    def update(self, n: int, values: Sequence[float] | None, feasible: bool) -> None:
        if self.bar is None:
            return
        if values is not None and len(values) == 1 and feasible and values[0] < self.best:
            self.best = values[0]
        self.bar.update(n)
        if math.isfinite(self.best):
            unit = f" {self.unit}" if self.unit else ""
            self.bar.set_postfix_str(f"{self.name}={self.best:{self.format}}{unit}",
                                     refresh=False)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


Objective = Callable[[list[dict]], list[tuple[Sequence[float], Mapping[str, float] | None]]]


def run_trials(study: optuna.Study,
               distributions: Mapping[str, optuna.distributions.BaseDistribution],
               evaluate: Objective, *, n_trials: int | None = None, target: int | None = None,
               batch: int = 1, progress: bool = True, desc: str = "search",
               shown: tuple[str, str, str] | None = None) -> int:
    """Run trials of ``study`` in an ask/tell loop; return how many this call finished.

    Parameters
    ----------
    study : optuna.Study
        From :func:`open_study` (its sampler is used).
    distributions : mapping of name -> optuna distribution
        The search space; every trial samples all of it.
    evaluate : callable
        ``evaluate(list_of_params) -> [(values, constraints), ...]``, one entry per params dict;
        ``constraints`` a mapping name -> value (``<= 0`` is feasible; stored with
        ``Trial.set_constraint``, which optuna's samplers honour) or ``None``. Evaluating a
        batch at once lets the objective vectorise.
    n_trials : int, optional
        Run this many trials (a worker's share).
    target : int, optional
        Stop when the study holds this many finished trials, counting those of earlier runs
        and of other workers (resume). At least one of ``n_trials`` / ``target`` is required.
    batch : int
        Trials asked before they are evaluated together (the sampler treats the pending ones
        as such; TPE's constant liar).
    progress : bool
        Show a tqdm bar on stderr.
    shown : (name, unit, format), optional
        How the bar names the best feasible value of a single objective, its unit and its
        format spec, e.g. ``("best robust abscissa", "1/s", "+.3f")`` (the report's format
        of the same number); default ``("best objective", "", ".4g")``.

    Notes
    -----
    Each trial is committed when told. A trial whose objective is not finite is told FAILED and
    counts against ``n_trials`` (so a broken objective cannot loop forever). A first SIGINT
    lets the batch in flight finish and be told, then raises KeyboardInterrupt; a second one
    interrupts at once and the trials in flight are told FAILED. Finished trials are kept.
    """
    if n_trials is None and target is None:
        raise ValueError("run_trials: give n_trials or target")
    if batch < 1:
        raise ValueError(f"run_trials: batch must be >= 1, got {batch}")
    _tag_run(study)
    fail_orphans(study)
    done0 = n_done(study)
    todo = n_trials if n_trials is not None else max(0, target - done0)
    if target is not None:
        todo = min(todo, max(0, target - done0))
    bar = _Progress(study, total=(done0 + todo), initial=done0, desc=desc, enabled=progress,
                    shown=shown)
    me = _worker_id()
    finished = attempted = 0
    pending: list = []
    try:
        with _deferred_sigint() as interrupted:
            while attempted < todo:
                if target is not None and n_trials is None and n_done(study) >= target:
                    break  # other workers finished the study
                k = min(batch, todo - attempted)
                attempted += k
                pending = []
                for _ in range(k):
                    pending.append(study.ask(dict(distributions)))
                    pending[-1].set_user_attr(_WORKER_ATTR, me)
                results = evaluate([t.params for t in pending])
                for t, (values, constraints) in zip(pending, results):
                    finished += _tell(study, t, values, constraints, bar)
                pending = []
                if interrupted():
                    raise KeyboardInterrupt
    except BaseException:
        for t in pending:   # in flight: told FAILED (those already told refuse, harmlessly)
            with contextlib.suppress(Exception):
                study.tell(t, state=TrialState.FAIL)
        raise
    finally:
        bar.close()
    return finished


def _tell(study, trial, values, constraints, bar) -> int:
    values = [float(v) for v in values]
    if not all(math.isfinite(v) for v in values):
        study.tell(trial, state=TrialState.FAIL)
        return 0
    feasible = True
    for key, c in (constraints or {}).items():
        trial.set_constraint(key, float(c))        # optuna's samplers read trial.constraints
        feasible &= float(c) <= 0.0
    study.tell(trial, values if len(values) > 1 else values[0])
    bar.update(1, values, feasible)
    return 1


@contextlib.contextmanager
def _deferred_sigint():
    """Defer the first SIGINT to the end of the current batch of trials (nothing is left half
    told); a second SIGINT interrupts at once. Only in the main thread (where signals go)."""
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    hits = []

    def handler(signum, frame):
        hits.append(signum)
        if len(hits) > 1:
            raise KeyboardInterrupt

    old = signal.signal(signal.SIGINT, handler)
    try:
        yield lambda: bool(hits)
    finally:
        signal.signal(signal.SIGINT, old)


# ----------------------------------------------------------------------------- stage helpers
# What every optuna-based stage (ppmd, apmd) needs in the same way: a study name that is a hash
# of the problem (the same problem resumes the same study), the samplers' settings, a storage
# URL fit to print, the bit check and the "quick" rule.
def hashed_study_name(prefix: str, problem: Mapping) -> str:
    """``PREFIX-HASH``: the first 10 hex digits of the SHA-1 of ``problem`` as sorted JSON."""
    h = hashlib.sha1(json.dumps(problem, sort_keys=True).encode())
    return f"{prefix}-{h.hexdigest()[:10]}"


def tpe_sampler(seed: int) -> optuna.samplers.TPESampler:
    """The single-objective sampler of the searches: multivariate TPE, 20 random start-up trials;
    it reads each trial's constraints (set by :func:`run_trials`) on its own."""
    return optuna.samplers.TPESampler(seed=seed, multivariate=True, n_startup_trials=20)


def nsga2_sampler(seed: int, population_size: int = 24) -> optuna.samplers.NSGAIISampler:
    """The multi-objective (pareto) sampler of the searches."""
    return optuna.samplers.NSGAIISampler(population_size=population_size, seed=seed)


def masked_url(url: str | None) -> str:
    """A storage URL fit to print and store (SQLAlchemy's form, ``postgresql+psycopg://``): the
    password hidden, no run parameter; ``"memory"`` for None."""
    if url is None:
        return "memory"
    try:
        return sqlalchemy.engine.make_url(storage_url(url)).render_as_string(hide_password=True)
    except Exception:  # noqa: BLE001 - only for display
        return url.split("@")[-1]


def require_pdc(drilling, stage: str, file: str = "<problem>") -> None:
    """Raise :class:`~dfwopt.core.errors.ProblemError` unless the drilling section's bit is a PDC bit
    (the linear delay models the searches evaluate are those of a PDC bit)."""
    if drilling.bit != "pdc":
        from dfwopt.core.errors import ProblemError
        raise ProblemError(file, "drilling.bit", f"the {stage} stage's linear (delay) model is "
                                                 "that of a PDC bit; set bit = 'pdc'")


def trial_target(n_trials: int, quick: bool, *, divisor: int, least: int) -> int:
    """Trials a search runs: ``n_trials``, or with ``quick`` ``max(least, n_trials // divisor)``
    (each stage states its ``divisor`` and ``least``)."""
    return max(int(least), int(n_trials) // int(divisor)) if quick else int(n_trials)


# ----------------------------------------------------------------------------- sequential batches
@contextlib.contextmanager
def study_lock(study: optuna.Study):
    """A lock on ``study`` shared by every process that uses its storage: a PostgreSQL advisory
    lock (released by the server when the holder's connection dies), a file lock beside a SQLite
    database (one host), a process-local lock for an in-memory storage."""
    storage = getattr(study._storage, "_backend", study._storage)
    engine = getattr(storage, "engine", None)
    key = int.from_bytes(hashlib.sha1(f"dfwopt:{study.study_name}".encode()).digest()[:8],
                         "big", signed=True)
    if engine is not None and engine.dialect.name == "postgresql":
        with engine.connect() as conn:
            conn.execute(sqlalchemy.text("SELECT pg_advisory_lock(:k)"), {"k": key})
            conn.commit()
            try:
                yield
            finally:
                conn.execute(sqlalchemy.text("SELECT pg_advisory_unlock(:k)"), {"k": key})
                conn.commit()
        return
    db = engine.url.database if engine is not None and engine.dialect.name == "sqlite" else None
    if db and db != ":memory:":
        with _file_lock(f"{db}.lock-{key & 0xFFFFFFFF:08x}"):
            yield
        return
    with _LOCAL_LOCK:
        yield


@contextlib.contextmanager
def _file_lock(path: str):
    """An exclusive ``flock`` on ``path`` that leaves no file behind.

    The holder removes the file before it unlocks. A process that opened the file before it was
    removed then holds a lock on a name that no longer exists, so after locking each process
    checks that ``path`` is still the file it locked, and tries again if not: at any time at
    most one process holds the lock of the file that ``path`` names.
    """
    import fcntl
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            try:
                same = os.stat(path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
        except BaseException:
            os.close(fd)
            raise
        if same:
            break
        os.close(fd)                                  # removed by the last holder: again
    try:
        yield
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
        os.close(fd)                                  # closing releases the lock


_LOCAL_LOCK = threading.RLock()
_CLAIM_VALUE_ATTR = "dfwopt_key"


def _same(a: float, b: float) -> bool:
    return a == b or abs(a - b) <= 1e-12 * max(abs(a), abs(b))


def claim_or_read(study: optuna.Study, param: str, keys: Sequence[float],
                  evaluate: Callable[[list[float]], Mapping[float, tuple[float, Mapping]]], *,
                  distribution: optuna.distributions.BaseDistribution,
                  poll_s: float = 0.5) -> tuple[list[dict], int]:
    """One batch of a sequential search: one trial per key (the trial's parameter ``param``).

    Returns ``(user attributes of each key's trial, in the order of keys; trials this call
    told)``. Keys whose trials are COMPLETE are read back; while any key's trial is RUNNING (a
    worker is evaluating the batch) this waits; otherwise the missing keys are claimed (one
    trial each, under :func:`study_lock`: no two workers claim the same key) and the whole batch
    is evaluated in one ``evaluate(keys) -> {key: (value, user_attrs)}`` call, so that a batch
    is always evaluated as the search without workers evaluates it. A claimed trial is told
    COMPLETE with its value and attributes, or FAILED when ``evaluate`` raises (it is then
    claimed again). Trials RUNNING for a process of this host that is gone are failed first
    (:func:`fail_orphans`); a worker killed on another host leaves its batch RUNNING, and
    this waits for it (fail those trials by hand).
    """
    keys = [float(k) for k in keys]
    me = _worker_id()
    sampler = study.sampler
    _tag_run(study)
    while True:
        with study_lock(study):
            fail_orphans(study)
            by_key: dict[int, optuna.trial.FrozenTrial] = {}
            running = False
            for t in study.get_trials(deepcopy=False):
                if t.state == TrialState.WAITING:        # enqueued by a process that died
                    study._storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
                    continue
                k = t.user_attrs.get(_CLAIM_VALUE_ATTR, t.params.get(param))
                if k is None:
                    continue
                for i, key in enumerate(keys):
                    if _same(float(k), key):
                        if t.state == TrialState.COMPLETE:
                            by_key[i] = t
                        elif t.state == TrialState.RUNNING:
                            running = True
            missing = [i for i in range(len(keys)) if i not in by_key]
            if not missing:
                return [dict(by_key[i].user_attrs) for i in range(len(keys))], 0
            claimed = []
            if not running:
                study.sampler = optuna.samplers.RandomSampler(seed=0)   # params are enqueued
                try:
                    for i in missing:
                        study.enqueue_trial({param: keys[i]},
                                            user_attrs={_CLAIM_VALUE_ATTR: keys[i],
                                                        _WORKER_ATTR: me})
                        t = study.ask({param: distribution})
                        claimed.append((i, t))
                finally:
                    study.sampler = sampler
        if running:
            time.sleep(poll_s)
            continue
        try:
            results = evaluate(keys)
            for i, t in claimed:
                value, attrs = results[keys[i]]
                for a, v in attrs.items():
                    t.set_user_attr(a, v)
                study.tell(t, float(value))
        except BaseException:
            for _, t in claimed:
                with contextlib.suppress(Exception):
                    study.tell(t, state=TrialState.FAIL)
            raise
        out = [None] * len(keys)
        for i, t in by_key.items():
            out[i] = dict(t.user_attrs)
        for i, t in claimed:
            out[i] = dict(study._storage.get_trial(t._trial_id).user_attrs)
        return out, len(claimed)


def load_worker_study(study: str, storage: str) -> optuna.Study:
    """Load study ``study`` from ``storage`` for a worker (ValueError when there is none)."""
    st = open_storage(storage)
    try:
        return optuna.load_study(study_name=study, storage=st)
    except KeyError:
        raise ValueError(f"study {study!r}: no such study in {masked_url(storage)} (a worker "
                         "joins a study that `dfwopt solve --storage URL` created)") from None


# ----------------------------------------------------------------------------- runs
# A run is one `dfwopt solve --storage URL`: a record study in the storage (its state, owner
# and start), and a tag on every study that the run works on, so that a worker can follow the
# run from study to study and `dfwopt studies` can say what belongs to what.
@dataclasses.dataclass(frozen=True)
class Run:
    """A run in progress (:func:`run_scope`)."""

    id: str          #: the run id, printed at the start; ``dfwopt worker --run ID``
    storage: str     #: the storage URL as given
    url: str         #: the storage URL naming the run: give it to the stages (:func:`with_run`)


@dataclasses.dataclass(frozen=True)
class RunRecord:
    """What the storage holds about a run (:func:`run_record`)."""

    id: str
    label: str       #: what ran (the problem's name)
    state: str       #: "running", "finished", "failed", "interrupted", or "lost" (see below)
    owner: str       #: ``HOST:PID`` of the process that ran it
    started: str     #: ISO 8601, UTC
    ended: str       #: ISO 8601, UTC; "" while running

    @property
    def over(self) -> bool:
        """True once no more studies can join the run: it ended, or its owner was on this host
        and is gone ("lost": killed by SIGKILL, so it could not record its end)."""
        return self.state != "running"


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _backend(study_or_storage):
    storage = getattr(study_or_storage, "_storage", study_or_storage)
    return getattr(storage, "_backend", storage)


def _tag_run(study: optuna.Study) -> None:
    """Add the run of the study's storage (:func:`with_run`), if any, to its ``dfwopt_runs``.

    Called when this process starts work on a study (:func:`run_trials`, :func:`claim_or_read`):
    by then the stage has stored the study's problem and target, so a worker that follows the
    run finds a study it can join."""
    run = getattr(_backend(study), "run", None)
    if run is None:
        return
    runs = list(study.user_attrs.get(RUNS_ATTR, []))
    if run not in runs:
        study.set_user_attr(RUNS_ATTR, runs + [run])


@contextlib.contextmanager
def run_scope(storage: str, label: str = "") -> Iterator[Run]:
    """Record a run in ``storage`` for the duration of the block.

    Creates the record ``dfwopt-run-ID`` (state "running", owner, start) and yields a
    :class:`Run`; give ``run.url`` to the stages as their storage, so that every study they work
    on is tagged with the run. On leaving, the record says how the block ended: "finished",
    "interrupted" (KeyboardInterrupt) or "failed" (any other exception); a process killed by
    SIGKILL leaves "running", which a worker on the same host reads as "lost". The run id is 8
    random hex digits (it names the run, it seeds nothing).
    """
    st = check_storage(storage)
    run_id = secrets.token_hex(4)
    with quiet_optuna():
        sid = st.create_new_study([optuna.study.StudyDirection.MINIMIZE], RUN_PREFIX + run_id)
    record = {"id": run_id, "label": str(label), "state": "running", "owner": worker_id(),
              "started": _now(), "ended": ""}
    st.set_study_user_attr(sid, _RUN_RECORD_ATTR, record)
    state = "failed"
    try:
        yield Run(run_id, storage, with_run(storage, run_id))
        state = "finished"
    except KeyboardInterrupt:
        state = "interrupted"
        raise
    finally:
        with contextlib.suppress(*_STORAGE_ERRORS):
            st.set_study_user_attr(sid, _RUN_RECORD_ATTR,
                                   record | {"state": state, "ended": _now()})


def _record(attrs: Mapping) -> RunRecord | None:
    r = attrs.get(_RUN_RECORD_ATTR)
    if not isinstance(r, dict):
        return None
    state = r.get("state", "running")
    host, _, pid = str(r.get("owner", "")).rpartition(":")
    if state == "running" and host == socket.gethostname() and pid.isdigit() \
            and not _pid_alive(int(pid)):
        state = "lost"
    return RunRecord(str(r.get("id", "")), str(r.get("label", "")), state,
                     str(r.get("owner", "")), str(r.get("started", "")),
                     str(r.get("ended", "")))


def run_records(storage: optuna.storages.BaseStorage) -> list[RunRecord]:
    """Every run recorded in ``storage``, oldest first."""
    return [r for s in sorted(storage.get_all_studies(), key=lambda s: s._study_id)
            if s.study_name.startswith(RUN_PREFIX) and (r := _record(s.user_attrs)) is not None]


def run_record(storage: optuna.storages.BaseStorage, run_id: str) -> RunRecord | None:
    """The record of run ``run_id`` (None: no such run in ``storage``)."""
    try:
        sid = storage.get_study_id_from_name(RUN_PREFIX + run_id)
    except KeyError:
        return None
    return _record(storage.get_study_user_attrs(sid))


def run_studies(storage: optuna.storages.BaseStorage, run_id: str) -> list[str]:
    """Names of the studies that run ``run_id`` worked on, in the order they were created."""
    return [s.study_name for s in sorted(storage.get_all_studies(), key=lambda s: s._study_id)
            if run_id in (s.user_attrs.get(RUNS_ATTR) or [])]


@dataclasses.dataclass(frozen=True)
class StudyRow:
    """One study of a storage, as ``dfwopt studies`` lists it (:func:`storage_rows`)."""

    name: str
    n_done: int            #: finished (complete or pruned) trials
    target: int | None     #: the stage's target number of trials (None: a sequential search)
    n_running: int         #: trials in flight
    n_failed: int
    state: str             #: "running", "complete", "open" or "idle" (see storage_rows)
    run: str               #: the last run that worked on it ("" if none)
    run_state: str         #: that run's state ("" if none)


def storage_rows(storage: optuna.storages.BaseStorage) -> tuple[list[StudyRow], list[RunRecord]]:
    """The studies a storage holds (run records left out) and its runs, oldest first.

    A study's state: "running" while trials are in flight; "complete" once it holds its target
    of finished trials; otherwise "open" while the run that last worked on it is running (more
    trials will come) and "idle" when none is (a solve of the same problem resumes it)."""
    runs = {r.id: r for r in run_records(storage)}
    rows = []
    for s in sorted(storage.get_all_studies(), key=lambda s: s._study_id):
        if s.study_name.startswith(RUN_PREFIX):
            continue
        trials = storage.get_all_trials(s._study_id, deepcopy=False)
        done = sum(t.state in _DONE for t in trials)
        running = sum(t.state == TrialState.RUNNING for t in trials)
        failed = sum(t.state == TrialState.FAIL for t in trials)
        target = s.user_attrs.get(_TARGET_ATTR)
        target = int(target) if isinstance(target, (int, float)) and target > 0 else None
        tags = s.user_attrs.get(RUNS_ATTR) or []
        run = str(tags[-1]) if tags else ""
        rec = runs.get(run)
        if running:
            state = "running"
        elif target is not None and done >= target:
            state = "complete"
        elif rec is not None and not rec.over:
            state = "open"
        else:
            state = "idle"
        rows.append(StudyRow(s.study_name, done, target, running, failed, state, run,
                             rec.state if rec is not None else ""))
    return rows, list(runs.values())


def follow_run(storage: str, run_id: str, join: Callable[[str], int], *,
               first: str | None = None, poll_s: float = 1.0,
               say: Callable[[str], None] = lambda _msg: None) -> dict[str, int]:
    """Join every study of run ``run_id`` as it appears, until the run is over.

    ``join(name)`` runs this worker's share of study ``name`` (the stage's ``run_worker``) and
    returns the trials it finished. Studies are joined once each, in the order they were created;
    with ``first`` the worker starts at that study and follows only those created after it (the
    run's successive studies). Between studies the worker polls the storage every ``poll_s``
    seconds; it returns when the run's record says it is over and every study the run worked on
    has been joined (a run killed by SIGKILL on another host leaves its record "running": the
    worker then waits until it is stopped). ``say`` receives one line per event. Returns
    ``{study name: trials finished}`` in the order joined.

    Raises
    ------
    ValueError
        No run ``run_id`` in the storage.
    """
    st = check_storage(storage)
    if run_record(st, run_id) is None:
        raise ValueError(f"run {run_id!r}: no such run in {shown_url(storage)} (`dfwopt solve "
                         "--storage URL` prints its run id at the start; `dfwopt studies "
                         "--storage URL` lists the runs)")
    joined: dict[str, int] = {}
    after = -1
    if first is not None:
        after = st.get_study_id_from_name(first)
        say(f"joining study {first}")
        joined[first] = join(first)
    waiting = False
    while True:
        rec = run_record(st, run_id)       # read the state first: then the studies listed
        ids = {s.study_name: s._study_id for s in st.get_all_studies()}   # below are all
        todo = [n for n in run_studies(st, run_id)                        # it will ever have
                if n not in joined and ids.get(n, -1) > after]
        if todo:
            waiting = False
            say(f"joining study {todo[0]} of run {run_id}")
            joined[todo[0]] = join(todo[0])
            continue
        if rec is None or rec.over:
            say(f"run {run_id} is {rec.state if rec else 'gone'}; joined {len(joined)} "
                f"{'study' if len(joined) == 1 else 'studies'}")
            return joined
        if not waiting:
            say(f"waiting for the next study of run {run_id}")
            waiting = True
        time.sleep(poll_s)
