"""Sweeps on a 2-worker local Dask cluster started here: results per point,
a failed point recorded with its error, and a re-run that skips finished
points."""

from __future__ import annotations

import csv
import json

import pytest

from pyilc.experiment.config import ConfigError, from_dict, with_settings
from pyilc.run.runner import IlcRun
from pyilc.run.sweep import SweepSpec, load_sweep, run_sweep

SWEEP = """
trials = 3
[plant]
fmu = "{fmu}"
stop_time = 0.5
step_size = 0.002
[law]
lead_samples = 20
[sweep]
laws = ["ocl-pd", "ocl-pd-beta"]
[sweep.grid]
"law.phi2" = [0.1, 0.2]
"plant.parameters.m_tip" = [0.1, 0.3, -1.0]
"""


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        yield c


def rows(out):
    with (out / "results.csv").open() as f:
        return list(csv.DictReader(f))


def test_sweep_on_a_two_worker_cluster_records_every_point_and_resumes(fmus, tmp_path, cluster):
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP.format(fmu=fmus[2]))
    spec = load_sweep(path)
    assert len(spec.points()) == 12
    out = tmp_path / "out"
    summary = run_sweep(spec, out, scheduler=cluster.scheduler_address, progress=False)
    first = rows(out)
    assert len(first) == 12 and len({r["point"] for r in first}) == 12
    failed = [r for r in first if r["status"] == "failed"]
    assert len(failed) == 4 and all("m_tip = -1 is below its minimum" in r["error"] for r in failed)
    ok = [r for r in first if r["status"] == "ok"]
    assert len(ok) == 8 and all(int(r["trials"]) == 3 for r in ok)
    # each point is the run of its configuration: the same numbers as a direct run here
    for r in (ok[0], ok[-1]):
        point = {"law.name": r["law"], **json.loads(r["settings"])}
        direct = IlcRun(from_dict(with_settings(spec.base, point)), tmp_path / f"direct_{r['point']}").run(progress=False)
        assert float(r["rms_first"]) == direct.metrics[0].rms_error
        assert float(r["rms_final"]) == direct.metrics[-1].rms_error
        assert float(r["max_abs_final"]) == direct.metrics[-1].max_abs_error
    assert len({r["rms_final"] for r in ok}) == 8  # every setting made a difference
    for law in ("ocl-pd", "ocl-pd-beta"):
        best = summary.laws[law]
        assert set(best.best_gains) == {"law.phi2"} and best.worst_final_rms == max(
            float(r["rms_final"]) for r in ok if r["law"] == law and json.loads(r["settings"]) == {
                **best.best_gains, "plant.parameters.m_tip": best.worst_case_plant["plant.parameters.m_tip"]})
        assert set(best.worst_case_plant) == {"plant.parameters.m_tip"}
    assert json.loads((out / "summary.json").read_text()) == summary.to_dict()
    assert (out / "sweep.png").stat().st_size > 10_000 and (out / "summary.json").exists()
    assert (out / "heatmap.png").stat().st_size > 10_000

    before = (out / "results.csv").read_text()
    run_sweep(spec, out, scheduler=cluster.scheduler_address, progress=False)
    assert (out / "results.csv").read_text() == before  # nothing rerun


def test_random_samples_and_bad_sweep_files(tmp_path):
    spec = SweepSpec(base={}, laws=["ocl-pd"], grid={"law.phi2": [0.1, 0.2]},
                     random={"plant.parameters.m_tip": (0.1, 0.3)}, samples=3, seed=1)
    points = spec.points()
    assert len(points) == 6 and all(0.1 <= p["plant.parameters.m_tip"] <= 0.3 for p in points)
    assert points == spec.points()  # seeded
    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep]\nlaws = ['ocl-pd']\n[sweep.random]\n\"law.phi2\" = [0.3, 0.1]\n")
    with pytest.raises(ConfigError, match=r"sweep.random.law.phi2"):
        load_sweep(bad)
    bad.write_text("trials = 3\n")
    with pytest.raises(ConfigError, match=r"no \[sweep\] table"):
        load_sweep(bad)


def test_the_settled_column_is_named_after_the_base_settled_after_s_and_is_not_swept(tmp_path):
    """results.csv's settled column carries the base configuration's settled_after_s (0.5 s: the name it always
    had); a sweep over settled_after_s is refused (the column is one for the sweep), and so is a re-run whose
    results.csv was written with another one, before anything is written."""
    from pyilc.run.sweep import result_fields
    assert result_fields()[8] == "rms_after_0.5s_final"
    spec = SweepSpec(base={"settled_after_s": 2.0, "plant": {"stop_time": 3.0}}, laws=["p"])
    assert spec.settled_after_s == 2.0 and result_fields(spec.settled_after_s)[8] == "rms_after_2.0s_final"
    with pytest.raises(ConfigError, match="cannot vary settled_after_s"):
        SweepSpec(base={}, laws=["p"], grid={"settled_after_s": [0.2, 0.4]})
    with pytest.raises(ConfigError, match="cannot vary settled_after_s"):
        SweepSpec(base={}, laws=["p"], random={"settled_after_s": (0.2, 0.4)}, samples=2)
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "results.csv").write_text(",".join(result_fields(0.5)) + "\n")
    with pytest.raises(ConfigError, match=r"results.csv's columns .* are not this sweep's .*rms_after_2.0s_final"):
        run_sweep(spec, out, progress=False)
    assert [p.name for p in out.iterdir()] == ["results.csv"]
