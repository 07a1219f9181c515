"""Population runs on Dask equal the in-process run: a local cluster of worker processes and a
running scheduler on the loopback interface (slow: the workers start and load the kernels)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from adrc_design.cli import main
from adrc_design.paper import paper_case
from adrc_design.studies.population import (
    PopulationSpec,
    parse_engine,
    population_case,
    run_population,
)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def case():
    return population_case(paper_case(),
                           spec=PopulationSpec(n=8, seed=5, duration=30e-6, designs=("ladrc", "pi")))


def _same(a, b):
    for k in a:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        assert (list(x) == list(y)) if x.dtype == object else np.array_equal(x, y, equal_nan=True), k


def test_local_cluster_of_two_equals_in_process(case, tmp_path):
    here = run_population(case, chunk=3)
    there = run_population(case, engine=parse_engine("local:2"), chunk=2, out=tmp_path / "run")
    assert there.engine.startswith("dask local cluster, 2") and there.computed == 4
    _same(here.result.columns, there.result.columns)
    assert here.result.statistics() == there.result.statistics()


def test_running_scheduler_on_loopback(tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None, silence_logs=40)
    try:
        f = tmp_path / "c.toml"
        f.write_text('[population]\nn = 4\ndesigns = ["ladrc"]\nduration = 3e-5\nchunk = 2\n')
        assert main(["population", "--config", str(f), "--json", "--quiet"]) == 0
        local = json.loads(capsys.readouterr().out)
        rc = main(["population", "--config", str(f), "--json", "--quiet", "--dask",
                   cluster.scheduler_address])
        remote = json.loads(capsys.readouterr().out)
        # Ctrl-C during a Dask run: the pending chunks are cancelled, the finished ones kept
        spec = PopulationSpec(n=6, seed=2, duration=30e-6, designs=("ladrc",))
        case = population_case(paper_case(), spec=spec)
        engine = parse_engine(cluster.scheduler_address)

        def stop(done, total):
            raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            run_population(case, engine=engine, out=tmp_path / "run", chunk=1, on_chunk=stop)
        kept = len(list((tmp_path / "run" / "parts").glob("*/part-*.parquet")))
        again = run_population(case, out=tmp_path / "run", chunk=2, resume=True)
    finally:
        cluster.close()
    assert kept == 1 and again.reused == 1
    _same(again.result.columns, run_population(case).result.columns)
    assert rc == 0 and remote["run"]["engine"] == f"dask scheduler {cluster.scheduler_address}"
    assert remote["statistics"] == local["statistics"] and remote["yield"] == local["yield"]


def test_ctrl_c_on_a_local_cluster_is_one_line(tmp_path):
    """Ctrl-C at the terminal reaches the whole process group: the workers leave it to the
    command, which answers in one line with exit 130 (no worker tracebacks)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    cmd = [sys.executable, "-m", "adrc_design.cli", "population", "--dask", "local:2",
           "--n", "4000", "--duration", "1e-4"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         start_new_session=True, text=True)
    try:
        seen = []
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:  # until the chunks run on the workers
            line = p.stderr.readline()
            seen.append(line)
            if "dask local cluster" in line or not line:
                break
        time.sleep(2.0)
        os.killpg(p.pid, signal.SIGINT)  # as the terminal does
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    after = [ln for ln in err.splitlines() if not ln.startswith("population: chunk")]
    assert p.returncode == 130, (seen, err)
    assert after == ["adrc-design population: interrupted"], err
