"""One meaning of ``jobs`` everywhere (synth/parallel.py): None automatic, -1 every core, N >= 1."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import PLANTS_DIR

from synth import parallel
from synth.cli import main
from synth.errors import ArgumentError
from synth.parallel import Execution


@pytest.mark.parametrize("jobs, tasks, small, expected", [
    (None, 100, False, 8),
    (None, 100, True, 1),
    (-1, 100, True, 8),
    (-1, 1, False, 1),
    (3, 100, False, 3),
    (3, 2, False, 2),
    (1, 100, False, 1),
])
def test_resolve_jobs(monkeypatch, jobs, tasks, small, expected):
    monkeypatch.setattr(parallel, "available_cores", lambda: 8)
    assert parallel.resolve_jobs(jobs, tasks=tasks, small=small) == expected


def test_more_workers_than_cores_are_capped_with_a_warning(monkeypatch):
    monkeypatch.setattr(parallel, "available_cores", lambda: 2)
    with pytest.warns(parallel.OversubscriptionWarning, match="using 2"):
        assert parallel.resolve_jobs(100, tasks=121) == 2
    with pytest.warns(parallel.OversubscriptionWarning, match="share the cores"):
        assert parallel.resolve_jobs(100, tasks=121, oversubscribe=True) == 100
    assert parallel.resolve_jobs(100, tasks=121, backend="dask") == 100  # a cluster's size is its own


def test_the_cli_shows_the_cap_as_one_warning_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(parallel, "available_cores", lambda: 1)
    out = tmp_path / "a.json"
    assert main(["solve", str(PLANTS_DIR / "ip02-networked-h2.toml"), "--out", str(out), "--jobs", "4",
                 "--quiet"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["synth: warning: 4 workers asked for, 1 core available: using 1 (more would only share the "
                   "cores, each starting, importing and compiling on its own)"]


@pytest.mark.parametrize("bad", [0, -2, 1.5, True, "2"])
def test_bad_jobs_name_the_argument(bad):
    with pytest.raises(ArgumentError) as err:
        parallel.resolve_jobs(bad)
    assert err.value.argument == "jobs"


def test_split_covers_every_index_once():
    for count, jobs in ((10, 1), (10, 2), (3, 4), (121, 2)):
        chunks = parallel.split(count, jobs)
        assert np.array_equal(np.concatenate(chunks), np.arange(count))
        assert len(chunks) == (1 if jobs == 1 else min(count, jobs * parallel.CHUNKS_PER_JOB))


def _square(x):
    return x * x


def test_run_tasks_in_process_and_with_workers_agree():
    tasks = [(k,) for k in range(7)]
    seen = []
    one = parallel.run_tasks(_square, tasks, jobs=1, on_result=lambda k, r: seen.append(k))
    two = parallel.run_tasks(_square, tasks, jobs=2)
    assert one == two == [k * k for k in range(7)] and sorted(seen) == list(range(7))


def test_jobs_minus_one_in_every_command(tmp_path, capsys):
    """--jobs -1 (every core) is accepted by solve (a Metzler grid) and verify alike; 0 is refused."""
    spec = tmp_path / "s.toml"
    text = (PLANTS_DIR / "ip02-networked-h2.toml").read_text().replace("step = 0.1", "step = 0.5")
    spec.write_text(text)
    out = tmp_path / "a.json"
    assert main(["solve", str(spec), "--out", str(out), "--jobs", "-1", "-q"]) == 0
    assert main(["verify", str(out), "--jobs", "-1"]) == 0
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        main(["solve", str(spec), "--out", str(out), "--jobs", "0"])
    assert exc.value.code == 2 and "expected N >= 1 (or -1 for every core)" in capsys.readouterr().err


def test_execution_sets_the_options_of_the_runs_inside():
    """``with parallel.execution(...)`` gives the options of every run inside it; a call's own wins."""
    assert parallel.current() == parallel.DEFAULT == Execution()
    assert (parallel.DEFAULT.backend, parallel.DEFAULT.jobs, parallel.DEFAULT.progress) == ("loky", None, None)
    with parallel.execution(backend="threading") as ex:
        assert parallel.current() is ex and ex.backend == "threading" and ex.scheduler is None
        assert parallel.current(Execution(jobs=3)) == Execution(jobs=3, backend="loky")
        assert parallel.run_tasks(pow, [(2, 3), (3, 2)], jobs=2) == [8, 9]
        with parallel.execution(progress=False):           # fields change the enclosing block's
            assert parallel.current() == Execution(backend="threading", progress=False)
        with parallel.execution(Execution(jobs=2)):          # an Execution replaces them
            assert parallel.current() == Execution(jobs=2)
    with parallel.execution(scheduler="tcp://127.0.0.1:8786"):  # a scheduler means dask
        assert (parallel.current().backend, parallel.current().scheduler) == ("dask", "tcp://127.0.0.1:8786")
    assert parallel.current() is parallel.DEFAULT
    with pytest.raises(ArgumentError) as e:
        with parallel.execution(backend="loky", scheduler="tcp://127.0.0.1:8786"):
            pass
    assert e.value.argument == "scheduler"
    for bad, argument in (({"workers": 2}, "workers"), ({"jobs": 0}, "jobs")):
        with pytest.raises(ArgumentError) as e:
            with parallel.execution(**bad):
                pass
        assert e.value.argument == argument
    with pytest.raises(ArgumentError) as e:
        with parallel.execution(Execution(), jobs=2):
            pass
    assert e.value.argument == "options"
    with pytest.raises(ArgumentError) as e:
        parallel.current({"jobs": 2})
    assert e.value.argument == "execution"


@pytest.mark.parametrize("fields, argument", [
    ({"jobs": 0}, "jobs"), ({"jobs": -2}, "jobs"), ({"jobs": 1.5}, "jobs"), ({"jobs": True}, "jobs"),
    ({"backend": "spark"}, "backend"), ({"backend": "loky", "scheduler": "tcp://127.0.0.1:8786"}, "scheduler"),
    ({"scheduler": 8786}, "scheduler"), ({"progress": 1}, "progress"), ({"progress": "yes"}, "progress"),
    ({"oversubscribe": None}, "oversubscribe"),
])
def test_bad_execution_fields_name_the_field(fields, argument):
    with pytest.raises(ArgumentError) as err:
        Execution(**fields)
    assert err.value.argument == argument


def test_execution_resolves_its_workers_and_progress(monkeypatch):
    monkeypatch.setattr(parallel, "available_cores", lambda: 2)
    ex = Execution(jobs=np.int64(3), progress=np.bool_(True), oversubscribe=True)
    assert type(ex.jobs) is int and ex.progress is True and ex.shows_progress(long=False)
    with pytest.warns(parallel.OversubscriptionWarning, match="share the cores"):
        assert ex.workers(tasks=100) == 3
    with pytest.warns(parallel.OversubscriptionWarning, match="using 2"):
        assert Execution(jobs=3).workers(tasks=100) == 2
    assert Execution().workers(tasks=100, small=True) == 1 and Execution().workers(tasks=100) == 2
    assert not Execution().shows_progress(long=False) and Execution().shows_progress(long=True)
    assert not Execution(progress=False).shows_progress(long=True)
    with pytest.raises(dataclasses.FrozenInstanceError):
        ex.jobs = 1


#: Names of execution options that only an Execution carries.
EXECUTION_OPTIONS = {"jobs", "backend", "scheduler", "progress", "oversubscribe"}


def test_no_maths_function_takes_an_execution_option():
    """The maths take one ``execution=`` (or run inside an ``execution`` block), never the options one by one:
    no public function or method of synth.synthesis, synth.problems or synth.analysis, nor the pipeline's,
    verify's and the methods' entry points, has a parameter named jobs, backend, scheduler, progress or
    oversubscribe."""
    import importlib
    import inspect
    import pkgutil

    import synth

    names = ["synth.pipeline", "synth.verify", "synth.checks.network", "synth.methods.base"]
    for pkg in ("synth.synthesis", "synth.problems", "synth.analysis", "synth.methods", "synth.certificates"):
        mod = importlib.import_module(pkg)
        names += [pkg] + [f"{pkg}.{m.name}" for m in pkgutil.walk_packages(mod.__path__) if not m.ispkg]
        names += [f"{pkg}.{m.name}" for m in pkgutil.walk_packages(mod.__path__) if m.ispkg]
    found, seen = [], 0
    for name in sorted(set(names)):
        mod = importlib.import_module(name)
        for attr, obj in vars(mod).items():
            if attr.startswith("_") or getattr(obj, "__module__", None) != name:
                continue
            funcs = [(attr, obj)] if inspect.isfunction(obj) else []
            if inspect.isclass(obj):   # its methods (a result's fields, as GridResult.jobs, are records)
                funcs += [(f"{attr}.{k}", v) for k, v in vars(obj).items()
                          if inspect.isfunction(v) and not k.startswith("_")]
            for label, f in funcs:
                seen += 1
                bad = EXECUTION_OPTIONS & set(inspect.signature(f).parameters)
                if bad:
                    found.append(f"{name}.{label}: {sorted(bad)}")
    assert seen > 200 and found == [], found
    assert "execution" in inspect.signature(synth.lm_h2).parameters
    assert "execution" in inspect.signature(synth.solve_spec).parameters


def test_solve_with_an_unreachable_scheduler_is_one_line_and_writes_nothing(tmp_path, capsys, monkeypatch):
    pytest.importorskip("dask.distributed")
    monkeypatch.setattr(parallel, "SCHEDULER_TIMEOUT", 0.5)
    out = tmp_path / "a.json"
    assert main(["solve", str(PLANTS_DIR / "ip02-networked-h2.toml"), "--out", str(out),
                 "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("synth: error: --scheduler: could not connect to the dask scheduler") and err.count("\n") == 1
    assert not out.exists()


@pytest.mark.slow
def test_solve_on_an_existing_cluster_gives_the_in_process_design(tmp_path, capsys):
    """Issue 15 item 4: `synth solve --scheduler ADDRESS` runs the search on a running cluster (here a
    local one of 2 workers) and writes the design the in-process run writes."""
    import json

    distributed = pytest.importorskip("dask.distributed")
    spec = PLANTS_DIR / "ip02-trio-network.toml"
    here, there = tmp_path / "here.json", tmp_path / "there.json"
    assert main(["solve", str(spec), "--out", str(here), "--jobs", "1", "-q"]) == 0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        assert main(["solve", str(spec), "--out", str(there), "--jobs", "2", "-q",
                     "--scheduler", cluster.scheduler_address]) == 0
    a, b = json.loads(here.read_text()), json.loads(there.read_text())
    assert b["extra"]["backend"] == "dask" and a["extra"]["backend"] == "in-process"
    assert b["costs"]["guaranteed"] == pytest.approx(a["costs"]["guaranteed"], rel=1e-12)
    assert b["controller"]["metzler"] == a["controller"]["metzler"]
    assert main(["verify", str(there)]) == 0


def test_a_large_parallel_batch_reports_progress_every_two_percent():
    """A 40 401-point grid on 2 workers was 8 chunks: the progress line (one step per returned
    chunk) first moved at 12 % after a minute, then by 25 % (issue 19). Now 50 chunks, 2 % each;
    small batches keep a few chunks per worker."""
    chunks = parallel.split(40401, 2)
    assert len(chunks) == 50 and max(c.size for c in chunks) <= 0.02 * 40401 + 1
    assert np.array_equal(np.concatenate(chunks), np.arange(40401))
    assert len(parallel.split(89, 2)) == 8 and len(parallel.split(1000, 2)) == 20
    assert len(parallel.split(40401, 1)) == 1
