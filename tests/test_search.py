"""Optuna study machinery: storage URLs, resume, interrupted runs, workers on PostgreSQL."""
from __future__ import annotations

import glob
import os
import pwd
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import optuna
import pytest
from optuna.distributions import FloatDistribution
from optuna.trial import TrialState

from dfwopt import search

SPACE = {"x": FloatDistribution(-2.0, 2.0), "y": FloatDistribution(-2.0, 2.0)}


def _quadratic(params):
    return [([(p["x"] - 0.3) ** 2 + (p["y"] + 0.1) ** 2], None) for p in params]


def _study(url, name="s", seed=0):
    st = search.open_storage(url)
    with search.quiet_optuna():
        s = search.open_study(name, st, directions=["minimize"], problem={"what": "quadratic"})
    s.sampler = optuna.samplers.TPESampler(seed=seed)
    return s


# ----------------------------------------------------------------------------- URLs
@pytest.mark.parametrize("url, expected", [
    ("postgresql://u@h/db", "postgresql+psycopg://u@h/db"),
    ("postgres://u:pw@h:5433/db", "postgresql+psycopg://u:pw@h:5433/db"),
    ("postgresql+psycopg://u@h/db", "postgresql+psycopg://u@h/db"),
    ("sqlite:////tmp/a.db", "sqlite:////tmp/a.db"),
])
def test_storage_url_rewrites_plain_postgresql_to_psycopg3(url, expected):
    assert search.storage_url(url) == expected


@pytest.mark.parametrize("bad", ["ppmd.db", "mongodb://h/db", "", None])
def test_storage_url_rejects_what_is_not_a_supported_url(bad):
    with pytest.raises(ValueError, match="storage"):
        search.storage_url(bad)


# ----------------------------------------------------------------------------- resume
def test_rerun_resumes_without_redoing_trials(tmp_path):
    url = search.sqlite_url(tmp_path / "r.db")
    s = _study(url)
    assert search.run_trials(s, SPACE, _quadratic, target=6, progress=False) == 6
    first = [(t.number, t.params) for t in s.trials]
    s2 = _study(url)                                   # a new process would do the same
    assert search.run_trials(s2, SPACE, _quadratic, target=14, progress=False) == 8
    again = _study(url)
    assert search.run_trials(again, SPACE, _quadratic, target=14, progress=False) == 0
    trials = again.get_trials(states=(TrialState.COMPLETE,))
    assert sorted(t.number for t in trials) == list(range(14))
    assert [(t.number, t.params) for t in trials[:6]] == first      # kept as they were


def test_same_seed_same_trials_and_resume_does_not_replay_startup():
    def run(seed):
        st = optuna.storages.InMemoryStorage()
        s = search.open_study("a", st, directions=["minimize"], problem={"p": 1})
        s.sampler = optuna.samplers.TPESampler(seed=search.derived_seed(seed, 0))
        search.run_trials(s, SPACE, _quadratic, n_trials=8, progress=False)
        return [t.params for t in s.trials]
    assert run(3) == run(3)
    assert run(3) != run(4)
    assert search.derived_seed(3, 0) != search.derived_seed(3, 8)


def test_open_study_refuses_a_different_problem_under_the_same_name(tmp_path):
    st = search.open_storage(search.sqlite_url(tmp_path / "p.db"))
    search.open_study("s", st, directions=["minimize"], problem={"a": 1})
    search.open_study("s", st, directions=["minimize"], problem={"a": 1})      # same: resumes
    with pytest.raises(ValueError, match="different problem"):
        search.open_study("s", st, directions=["minimize"], problem={"a": 2})
    with pytest.raises(ValueError, match="no such study"):
        search.open_study("other", st, directions=["minimize"])
    assert search.problem_of(optuna.load_study(study_name="s", storage=st)) == {"a": 1}


def test_nonfinite_objective_fails_the_trial_and_counts_against_n_trials():
    s = search.open_study("n", optuna.storages.InMemoryStorage(), directions=["minimize"],
                          problem={})
    done = search.run_trials(s, SPACE, lambda ps: [([float("nan")], None) for _ in ps],
                             n_trials=4, progress=False)
    assert done == 0 and [t.state for t in s.trials] == [TrialState.FAIL] * 4


_SLOW_WORKER = textwrap.dedent("""
    import sys, time, optuna
    from optuna.distributions import FloatDistribution
    from dfwopt import search
    st = search.open_storage(sys.argv[1])
    s = search.open_study("s", st, directions=["minimize"], problem={"what": "quadratic"})
    def slow(ps):
        time.sleep(0.05)
        return [([p["x"] ** 2], None) for p in ps]
    search.run_trials(s, {"x": FloatDistribution(-1, 1)}, slow, target=1000, progress=False)
""")


def _kill_after(url, sig, n_first=3):
    proc = subprocess.Popen([sys.executable, "-c", _SLOW_WORKER, url], stderr=subprocess.PIPE)
    st = search.open_storage(url)
    t0 = time.time()
    while time.time() - t0 < 60:
        time.sleep(0.1)
        try:
            s = optuna.load_study(study_name="s", storage=st)
        except KeyError:
            continue
        if search.n_done(s) >= n_first:
            break
    proc.send_signal(sig)
    proc.wait(timeout=30)
    return optuna.load_study(study_name="s", storage=st), proc


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_killed_run_loses_at_most_the_trials_in_flight(tmp_path, sig):
    url = search.sqlite_url(tmp_path / "k.db")
    s, proc = _kill_after(url, sig)
    done = search.n_done(s)
    states = [t.state for t in s.trials]
    assert done >= 3
    assert len(states) - done <= 1                     # at most the one trial in flight
    if sig == signal.SIGINT:
        assert TrialState.RUNNING not in states        # told FAILED on KeyboardInterrupt
    else:
        # a kill between ask and the owner's tag leaves an untagged trial (not ours to fail)
        owned = [t for t in s.trials if t.state == TrialState.RUNNING
                 and "dfwopt_worker" in t.user_attrs]
        assert search.fail_orphans(s) == len(owned)
        assert not [t for t in s.trials if t.state == TrialState.RUNNING
                    and "dfwopt_worker" in t.user_attrs]
    s.sampler = optuna.samplers.RandomSampler(seed=1)
    ran = search.run_trials(s, {"x": FloatDistribution(-1, 1)},
                            lambda ps: [([p["x"] ** 2], None) for p in ps],
                            target=done + 5, progress=False)
    assert ran == 5 and search.n_done(s) == done + 5


# ----------------------------------------------------------------------------- PostgreSQL
def _pg_binaries():
    found = {}
    for name in ("initdb", "pg_ctl"):
        path = shutil.which(name)
        if path is None:
            cands = sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"),
                           key=lambda p: int(Path(p).parts[3]) if Path(p).parts[3].isdigit() else 0)
            path = cands[-1] if cands else None
        found[name] = path
    return found


@pytest.fixture(scope="module")
def postgres_url():
    """A throwaway PostgreSQL server on a unix socket in a temporary directory."""
    bins = _pg_binaries()
    if not all(bins.values()):
        pytest.skip("PostgreSQL server binaries (initdb, pg_ctl) not found on PATH or under "
                    "/usr/lib/postgresql/*/bin; install Debian's postgresql to run this test")
    base = Path(tempfile.mkdtemp(prefix="dfwopt-pg-", dir="/tmp"))   # short: socket path limit
    prefix = []
    if os.geteuid() == 0:                              # initdb refuses to run as root
        user = next((u for u in ("postgres", "nobody") if _has_user(u)), None)
        if user is None or shutil.which("runuser") is None:
            pytest.skip("running as root with no unprivileged user (postgres/nobody) or runuser")
        os.chown(base, pwd.getpwnam(user).pw_uid, pwd.getpwnam(user).pw_gid)
        prefix = ["runuser", "-u", user, "--"]
    data, log = base / "data", base / "log"
    subprocess.run(prefix + [bins["initdb"], "-D", str(data), "-A", "trust", "-U", "postgres",
                             "--no-sync", "-E", "UTF8"], check=True, capture_output=True)
    subprocess.run(prefix + [bins["pg_ctl"], "-D", str(data), "-l", str(log), "-w", "-t", "60",
                             "-o", f"-k {base} -c listen_addresses='' -F", "start"],
                   check=True, capture_output=True)
    try:
        yield f"postgresql://postgres@/postgres?host={base}"
    finally:
        subprocess.run(prefix + [bins["pg_ctl"], "-D", str(data), "-m", "immediate", "-w",
                                 "stop"], capture_output=True)
        shutil.rmtree(base, ignore_errors=True)


def _has_user(name):
    try:
        pwd.getpwnam(name)
        return True
    except KeyError:
        return False


@pytest.mark.postgres
def test_postgres_storage_round_trip(postgres_url):
    s = _study(postgres_url, name="roundtrip")
    assert search.run_trials(s, SPACE, _quadratic, n_trials=5, progress=False) == 5
    again = optuna.load_study(study_name="roundtrip", storage=search.open_storage(postgres_url))
    assert search.n_done(again) == 5 and search.problem_of(again) == {"what": "quadratic"}


@pytest.mark.postgres
def test_two_ppmd_workers_share_one_postgres_study(postgres_url):
    """Two `dfwopt worker` processes on one study: the trial count is the sum, no duplicates."""
    ppmd = pytest.importorskip("dfwopt.ppmd")      # needs the linear models and the simulator
    from dfwopt.drillstring import Drilling

    spec = ppmd.PPMDSpec(kind="robust", n_trials=1000, envelope_grid=(2, 2))
    name = ppmd.create_study(spec, Drilling(), postgres_url, seed=5)
    n_each = 6
    code = ("import sys; from dfwopt.ppmd import run_worker; "
            "print(run_worker(sys.argv[1], sys.argv[2], int(sys.argv[3]), progress=False))")
    procs = [subprocess.Popen([sys.executable, "-c", code, name, postgres_url, str(n_each)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [o[1][-2000:] for o in outs]
    assert [int(o[0].split()[-1]) for o in outs] == [n_each, n_each]
    study = optuna.load_study(study_name=name, storage=search.open_storage(postgres_url))
    trials = study.get_trials()
    assert len(trials) == 2 * n_each                               # nothing lost, nothing extra
    assert all(t.state == TrialState.COMPLETE for t in trials)
    assert sorted(t.number for t in trials) == list(range(2 * n_each))   # no duplicates
    owners = {t.user_attrs["dfwopt_worker"] for t in trials}
    assert len(owners) == 2                                        # both workers contributed
