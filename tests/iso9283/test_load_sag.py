"""The stated load in the twin: ``simulate --iso9283 --compliance --load-kg KG`` runs the test with the
twin's gravity model carrying KG at the probe (its link masses those of the rated payload), and the
run states the load for ``evaluate``.

The sag the payload adds is checked against a hand computation with no kincal gravity code: the
payload's weight F at the target gives the joint torques τ = Jᵀ F (J the true arm's position
Jacobian by finite differences), the springs turn the joints by τ / k, and the target moves by
J · K⁻¹ · Jᵀ · F — linear in the load, so two loads differ by that of their difference.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from kincal.cli import main
from kincal.sim.gravity import DEFAULT_STIFFNESS_NM_PER_RAD, STANDARD_GRAVITY

CUBE = "cube:-185.464,-370.292,370.281,200"  # a TX60 test cube (tests/system/adversarial/_common.py)


def _run(tmp_path, name, *extra):
    out = tmp_path / f"{name}.csv"
    assert main(["simulate", "--robot", "staubli-tx60", "--seed", "1", "--iso9283", "--compliance", "--region", CUBE,
                 "--cycles", "2", "-o", str(out), "--truth", str(tmp_path / f"{name}.json"), *extra]) == 0
    return pd.read_csv(out), json.loads((tmp_path / f"{name}.json").read_text())


@pytest.mark.slow  # three simulated runs and an evaluation through the CLI: ~5 s on the loaded machine
def test_the_stated_load_is_the_twins_payload_and_sags_it_as_a_hand_computation(tmp_path, capsys):
    from kincal.sim.truth import truth_from_dict

    rated, rated_truth = _run(tmp_path, "rated")
    light, light_truth = _run(tmp_path, "light", "--load-kg", "0")
    heavy, heavy_truth = _run(tmp_path, "heavy", "--load-kg", "6")
    assert "gravity compliance with a 6 kg payload" in capsys.readouterr().out
    # The truth records the load; the arm's links keep the rated payload's masses (3 kg × 4, 4, 2.5, 1, 0.5, 0.2).
    links = [12.0, 12.0, 7.5, 3.0, 1.5, 0.6]
    assert rated_truth["compliance"]["payload_kg"] == 3.0
    for t, kg in ((light_truth, 0.0), (heavy_truth, 6.0)):
        assert t["compliance"]["payload_kg"] == kg
        np.testing.assert_allclose(t["compliance"]["link_masses_kg"], links, rtol=1e-12)
    assert "load_kg" not in rated.columns and (heavy["load_kg"] == 6).all() and (light["load_kg"] == 0).all()
    xyz = ["x", "y", "z"]
    moved = heavy[xyz].to_numpy() - light[xyz].to_numpy()  # the same seed: the same scatter and noise draws
    # The hand computation at each step's commanded joints, on the twin's true arm.
    truth = truth_from_dict(light_truth)
    model = truth.target_model()
    q = np.deg2rad(light[[f"q{j}" for j in range(1, 7)]].to_numpy())
    qt = truth.robot.to_model_joints(q) + truth.joint_offsets
    qt = qt + truth.deflection(q)  # the arm already sagging under its links and no payload
    h = 1e-7
    J = np.stack([(model.fk(qt + h * e)[:, :3, 3] - model.fk(qt - h * e)[:, :3, 3]) / (2 * h) for e in np.eye(6)],
                 axis=2)  # (N, 3, 6) mm/rad
    F = 6.0 * STANDARD_GRAVITY * np.array([0.0, 0.0, -1.0])  # N, base frame
    dq = np.einsum("nij,i->nj", J / 1000.0, F) / np.array(DEFAULT_STIFFNESS_NM_PER_RAD)  # rad
    hand = np.einsum("nij,nj->ni", J, dq) @ truth.rig.tracker_T_base[:3, :3].T  # mm, tracker frame
    print(f"6 kg against 0 kg: the target sags by {np.linalg.norm(moved, axis=1).min():.4f} … "
          f"{np.linalg.norm(moved, axis=1).max():.4f} mm; hand computation within "
          f"{np.abs(moved - hand).max():.2e} mm")
    assert np.linalg.norm(moved, axis=1).min() > 0.02  # 6 kg on a 3 kg-class arm: tens of µm and more
    np.testing.assert_allclose(moved, hand, atol=2e-3 * np.abs(hand).max() + 1e-5)
    # The rated load's run lies between, by the same linear law (3 kg of 6).
    np.testing.assert_allclose(rated[xyz].to_numpy() - light[xyz].to_numpy(), hand / 2, atol=2e-3 * np.abs(hand).max()
                               + 1e-5)
    # evaluate takes the run's load as its stated test condition (and a disagreeing --load-kg is refused).
    res = tmp_path / "r.json"
    assert main(["iso9283", "evaluate", str(tmp_path / "heavy.csv"), "--robot", "staubli-tx60", "--min-cycles", "2",
                 "-o", str(res)]) == 0
    cond = json.loads(res.read_text())["test_conditions"]
    assert cond["load_kg"] == 6 and cond["load_pct_of_rated"] == pytest.approx(200.0)
    assert main(["iso9283", "evaluate", str(tmp_path / "heavy.csv"), "--robot", "staubli-tx60", "--min-cycles", "2",
                 "-o", str(tmp_path / "bad.json"), "--load-kg", "3"]) == 2 and not (tmp_path / "bad.json").exists()
