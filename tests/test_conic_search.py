"""``solve(..., backend="conic")`` and ``icr-opt solve --backend conic`` search on the conic backend."""

from __future__ import annotations

import json

import pytest

import icr_opt
from icr_opt.backends.conic import solver
from icr_opt.cli import main
from icr_opt.search import find_fc_grasp


@pytest.mark.parametrize("name,seed", [("paper_ex1", 1), ("paper_ex3", 2), ("rigid_box", 0), ("four_bar", 1)])
def test_conic_search_result_is_fc_by_both_backends(name, seed):
    obj = icr_opt.load_object(name)
    solver.clear_cache()
    sol = icr_opt.solve(obj, seed=seed, backend="conic")
    s = sol.search
    # every step of the search asked the conic backend (one FC LP per visited grasp that reaches the LP)
    assert solver.cache_info()["fc_polyhedral"]["solves"] >= s.iterations + 1
    for backend in ("hull", "conic"):
        res = icr_opt.analyze_grasp(obj, s.grasp, backend=backend)
        assert res.force_closure and not res.fc.undecided
        assert res.quality > 0
    assert sol.icrs.backend == "conic"
    assert sol.icrs.quality == pytest.approx(icr_opt.analyze_grasp(obj, s.grasp, backend="hull").quality, rel=1e-9)


def test_hull_search_is_unchanged_and_asks_no_solver():
    obj = icr_opt.load_object("paper_ex2")
    for seed in (0, 3):
        solver.clear_cache()
        sol = icr_opt.solve(obj, seed=seed)
        assert solver.cache_info() == {}
        ref = find_fc_grasp(obj, seed=seed)
        assert sol.search.grasp.pairs() == ref.grasp.pairs()
        assert sol.search.iterations == ref.iterations and sol.search.path == ref.path


def test_cli_solve_backend_conic_searches_on_conic(tmp_path, capsys):
    out = tmp_path / "r.json"
    solver.clear_cache()
    rc = main(["solve", "paper_ex1", "--seed", "1", "--backend", "conic", "--out", str(out), "--quiet"])
    capsys.readouterr()
    assert rc == 0
    data = json.loads(out.read_text())
    conic_search = find_fc_grasp(icr_opt.load_object("paper_ex1"), seed=1, backend="conic")
    hull_search = find_fc_grasp(icr_opt.load_object("paper_ex1"), seed=1)
    assert conic_search.grasp.pairs() != hull_search.grasp.pairs()   # the two searches differ on this seed
    written = [(c["link"], c["index"]) for c in data["grasp"]["contacts"]]
    assert written == [tuple(p) for p in conic_search.grasp.pairs()]
    with pytest.raises(SystemExit):
        main(["solve", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "search of solve always uses hull" not in text and "also the grasp search" in text
