"""The paper's experiment at reduced size: structure, exactness of kincal's conversion, the paper's loss."""

import numpy as np
import pytest

from kincal.sim.experiment import METHOD_LABELS, PAPER, run_experiment, run_trial, summary_table


@pytest.fixture(scope="module")
def exp():
    return run_experiment(seed=3, trials=1, n_cal=40, n_test=20, n_region=15)


def test_table_structure(exp):
    keys = [m["key"] for m in exp["methods"]]
    assert keys == ["before", "paper-mdh", "paper-zrm", "paper-zrm-mdh", "zrm", "hayati-mdh", "zrm-mdh"]
    for m in exp["methods"]:
        assert m["label"] == METHOD_LABELS[m["key"]]
        assert m["paper"] == PAPER.get(m["key"])
        t = m["test"]
        assert len(t["pos_mean_abs"]) == 3 and len(t["rot_mean_abs"]) == 3
        assert set(m["regions"]) == {"centre", "up", "down", "left", "right"}
        assert np.isfinite(t["pos_mean"]) and t["pos_mean"] > 0
    table = summary_table(exp, "position")
    assert [c.header for c in table.columns] == ["method", "x mm", "y mm", "z mm", "mean mm", "regions mm"]
    rows = [[list(c.cells)[k] for c in table.columns] for k in range(table.row_count)]
    labels = [r[0] for r in rows]
    # one row per method, plus the published numbers under each method the paper reports
    assert [lab for lab in labels if "paper (published)" not in lab] == [m["label"] for m in exp["methods"]]
    mdh = labels.index(METHOD_LABELS["paper-mdh"])
    assert "paper (published)" in labels[mdh + 1]
    assert rows[mdh + 1][4] == "0.0810" and rows[mdh + 1][5] == "0.1320" and rows[mdh + 1][1] == f"{0.04185:.4f}"
    assert "paper (published)" not in labels[labels.index(METHOD_LABELS["zrm-mdh"]) + 1:]
    rot = summary_table(exp, "orientation")
    assert [c.header for c in rot.columns] == ["method", "rx mrad", "ry mrad", "rz mrad", "mean mrad"]


def test_exact_conversion_equals_zrm_and_paper_cpa_does_not(exp):
    by = {m["key"]: m["test"] for m in exp["methods"]}
    assert abs(by["zrm-mdh"]["pos_mean"] - by["zrm"]["pos_mean"]) < 1e-3  # 1 µm, in mm
    assert exp["conversion"]["zrm-mdh"] < 1e-9
    assert exp["conversion"]["paper-zrm-mdh"] > 1e-3
    assert abs(by["paper-zrm-mdh"]["pos_mean"] - by["paper-zrm"]["pos_mean"]) > 1e-3


def test_complete_methods_reach_noise_floor(exp):
    floor = exp["noise_floor"]["pos_mean"]
    by = {m["key"]: m["test"]["pos_mean"] for m in exp["methods"]}
    for k in ("zrm", "hayati-mdh", "zrm-mdh"):
        assert by[k] <= 1.2 * floor, (k, by[k], floor)
    assert by["before"] > 10 * by["zrm"]


def test_trials_in_parallel_match_serial():
    kw = dict(n_cal=35, n_test=10, n_region=8)
    par = run_experiment(seed=7, trials=2, workers=2, **kw)
    single = [run_trial(7 + k, n_cal=35, n_test=10, n_region=8) for k in range(2)]
    want = np.mean([s["methods"]["zrm"]["pos_mean"] for s in single])
    got = {m["key"]: m for m in par["methods"]}["zrm"]["test"]["pos_mean"]
    assert got == pytest.approx(want, rel=1e-9)
    assert {m["key"]: m for m in par["methods"]}["zrm"]["test"]["pos_mean_std"] > 0


def test_dask_local_cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False) as cluster:
        with distributed.Client(cluster) as client:
            e = run_experiment(seed=11, trials=2, scheduler=client, n_cal=35, n_test=10, n_region=8)
    assert e["trials"] == 2 and len(e["methods"]) == 7
