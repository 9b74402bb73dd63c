"""``verify`` cannot be fooled: it recomputes what it can, and its verdict agrees with what it prints.

* A result whose regions break the guarantee fails (exit 1), with an
  allowance far below q (issue repro: conic cone-rule regions of
  ``small_5link`` at fraction 0.5 have an end-point grasp with Q = 0.55 q).
* A hand-edited result (threshold, fraction, friction, quality, region
  indices) is refused as bad input: exit 2, one line naming the field.
* Exit status, ``failures`` and the printed verdict agree on every case, and
  a printed worst Q below q never comes with "guarantee holds".
"""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from icr_opt import load_grasp, load_object
from icr_opt.analysis import analyze_grasp
from icr_opt.cli import main
from icr_opt.errors import InputError
from icr_opt.icr import compute_icrs, verify_icrs
from icr_opt.io import dumps, read_json
from icr_opt.results_check import icr_result_from_dict
from icr_opt.search import find_fc_grasp
from icr_opt.tolerance import DEFAULT

DATA = Path(__file__).resolve().parent / "data"
OBJ5 = DATA / "small_5link_object.json"
BAD5 = DATA / "small_5link_conic_cone_result.json"  # written by `solve --backend conic --rule cone` before the fix


def run(capsys, argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def parse_verify(text: str) -> dict:
    q = float(re.search(r"threshold q = (\S+)", text).group(1))
    worst = float(re.search(r"worst Q seen = (\S+)", text).group(1))
    failures = int(re.search(r"failures: (\d+)", text).group(1))
    return {"q": q, "worst": worst, "failures": failures, "holds": "guarantee holds" in text,
            "violated": "GUARANTEE VIOLATED" in text}


def assert_consistent(rc: int, text: str) -> dict:
    v = parse_verify(text)
    assert rc in (0, 1)
    assert (rc == 0) == (v["failures"] == 0) == (not v["violated"])
    if v["worst"] < v["q"]:
        assert not v["holds"], text
    if v["holds"]:
        assert rc == 0 and v["worst"] >= v["q"]
    return v


def test_regions_that_break_the_guarantee_fail_verify(capsys):
    """Issue repro: worst Q 1.28e-8 against q = 2.31e-8 used to print 'failures: 0 -> guarantee holds'."""
    obj = load_object(OBJ5)
    bad = read_json(BAD5)
    worst = [(0, 54), (0, 99), (1, 170), (2, 30), (3, 3), (4, 71), (4, 105)]
    for (link, idx), r in zip(worst, bad["regions"]):
        assert r["link"] == link and idx in r["indices"]
    q_worst = analyze_grasp(obj, worst, mu=bad["friction"]).quality
    assert 0 < q_worst < 0.6 * bad["quality_threshold"]  # the grasp really breaks the guarantee
    rc, out, _ = run(capsys, ["verify", OBJ5, BAD5, "--samples", "20"])
    v = assert_consistent(rc, out)
    assert rc == 1 and v["failures"] >= 1 and v["worst"] == pytest.approx(q_worst, rel=1e-6)
    allowance = float(re.search(r"numerical allowance (\S+?)\)", out).group(1))
    assert allowance <= 2 * DEFAULT.zone_rtol * bad["quality_threshold"]  # ≪ q (it was 83 % of q)


def test_verify_allowance_is_small_against_q_not_sized_to_the_largest_wrench():
    obj = load_object(OBJ5)
    result = icr_result_from_dict(read_json(BAD5), obj, str(BAD5))
    v = verify_icrs(obj, result, samples=5)
    scale = 1.7  # largest primitive wrench of this grasp (force coordinates ~ 1 + μ)
    assert v.allowance <= DEFAULT.zone_rtol * 2 * v.threshold < 1e-6 * scale
    assert not v.ok and v.failures >= 1 and v.verdict == "GUARANTEE VIOLATED"


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """A hull result on paper_ex1 (fraction 0.5), written the way `solve --out` writes it."""
    tmp = tmp_path_factory.mktemp("verify")
    out = tmp / "good.json"
    assert main(["solve", "paper_ex1", "--quiet", "--seed", "1", "--out", str(out)]) == 0
    return tmp, out, json.loads(out.read_text())


def edited(tmp: Path, data: dict, name: str, change) -> Path:
    d = json.loads(json.dumps(data))
    change(d)
    p = tmp / f"{name}.json"
    p.write_text(json.dumps(d))
    return p


def _widen(d):
    """Every region grown to its whole contour: most grasps drawn from those are not even FC."""
    obj = load_object("paper_ex1")
    for r in d["regions"]:
        r["indices"] = list(range(len(obj.links[r["link"]].points)))


TAMPERED = {
    "threshold_zero": (lambda d: d.update(quality_threshold=0.0), "quality_threshold"),
    "threshold_lowered": (lambda d: d.update(quality_threshold=0.3 * d["quality"]), "quality_threshold"),
    "threshold_above_quality": (lambda d: d.update(quality_threshold=1.5 * d["quality"]), "quality_threshold"),
    "fraction_seven": (lambda d: d.update(fraction=7), "fraction"),
    "fraction_zero": (lambda d: d.update(fraction=0), "fraction"),
    "fraction_missing": (lambda d: d.pop("fraction"), "fraction"),
    "friction_changed": (lambda d: d.update(friction=2 * d["friction"]), "quality"),
    "quality_changed": (lambda d: d.update(quality=d["quality"] * (1 + 1e-3)), "quality"),
    "quality_lowered": (lambda d: d.update(quality=d["quality"] * 0.8), "quality"),
    "basis_changed": (lambda d: d.update(basis={"kind": "relative", "torque_length": 1.0}), "quality"),
    "duplicate_index": (lambda d: d["regions"][0]["indices"].append(d["regions"][0]["indices"][0]),
                        "regions[0].indices"),
    "index_out_of_range": (lambda d: d["regions"][1]["indices"].append(10 ** 6), "regions[1].indices"),
    "negative_index": (lambda d: d["regions"][1]["indices"].append(-1), "regions[1].indices"),
}


@pytest.mark.parametrize("name", sorted(TAMPERED))
def test_hand_edited_result_is_refused_naming_the_field(good, capsys, name):
    tmp, _, data = good
    change, field = TAMPERED[name]
    p = edited(tmp, data, name, change)
    rc, out, err = run(capsys, ["verify", "paper_ex1", p, "--samples", "5"])
    assert rc == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert f"{p}" in err and field in err, err


def test_untouched_result_verifies_and_agrees(good, capsys):
    _, out_path, data = good
    rc, out, _ = run(capsys, ["verify", "paper_ex1", out_path, "--samples", "50"])
    v = assert_consistent(rc, out)
    assert rc == 0 and v["q"] == pytest.approx(data["quality_threshold"], rel=1e-8)
    rc, text, _ = run(capsys, ["verify", "paper_ex1", out_path, "--samples", "50", "--json"])
    j = json.loads(text)
    assert rc == 0 and j["ok"] is True and j["failures"] == 0 and j["worst_quality"] >= j["threshold"] - j["allowance"]


def test_widened_region_fails_and_says_so(good, capsys):
    tmp, _, data = good
    p = edited(tmp, data, "widened", _widen)
    rc, out, _ = run(capsys, ["verify", "paper_ex1", p, "--samples", "100"])
    v = assert_consistent(rc, out)
    assert rc == 1 and v["failures"] > 0 and v["worst"] < v["q"]


def test_exit_status_and_verdict_agree_on_every_case(good, capsys, tmp_path):
    """Good, widened and the issue's broken result, in both print modes."""
    tmp, out_path, data = good
    cases = [("paper_ex1", out_path), ("paper_ex1", edited(tmp, data, "widened2", _widen)), (OBJ5, BAD5)]
    for obj, res in cases:
        rc, out, _ = run(capsys, ["verify", obj, res, "--samples", "30"])
        v = assert_consistent(rc, out)
        rc2, text, _ = run(capsys, ["verify", obj, res, "--samples", "30", "--json"])
        j = json.loads(text)
        assert rc2 == rc and j["ok"] == (rc == 0) and j["failures"] == v["failures"]
        assert j["ok"] == (j["worst_quality"] >= j["threshold"] - j["allowance"])


def test_verify_of_a_fresh_result_agrees_with_its_regions():
    """Library path: a just-computed result verifies; the worst Q is at least q up to the allowance."""
    obj = load_object("paper_ex2")
    from icr_opt.search import find_fc_grasp

    g = find_fc_grasp(obj, seed=2).grasp
    for rule in ("primitive", "cone", "paper"):
        res = compute_icrs(obj, g, fraction=0.6, rule=rule)
        if any(r.size == 0 for r in res.regions):
            continue
        v = verify_icrs(obj, res, samples=40, seed=1)
        assert v.ok and v.worst_quality >= v.threshold - v.allowance
        assert v.allowance <= 2 * DEFAULT.zone_rtol * v.threshold


def test_samples_above_the_cap_are_refused(good, capsys):
    _, out_path, _ = good
    with pytest.raises(SystemExit) as exc:
        main(["verify", "paper_ex1", str(out_path), "--samples", str(10 ** 9)])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "--samples" in err and len(err.strip().splitlines()) == 1
    obj = load_object("paper_ex1")
    res = icr_result_from_dict(read_json(out_path), obj)
    with pytest.raises(ValueError, match="samples"):
        verify_icrs(obj, res, samples=10 ** 9)


def test_recomputed_q0_uses_the_stored_friction_and_basis(good):
    """A result written with --mu is accepted when its numbers match that friction."""
    tmp = good[0]
    out = tmp / "mu.json"
    assert main(["solve", "paper_ex1", "--quiet", "--seed", "1", "--mu", "0.9", "--out", str(out)]) == 0
    obj = load_object("paper_ex1")
    res = icr_result_from_dict(read_json(out), obj)
    assert res.mu == pytest.approx(0.9)
    g = load_grasp(out)
    assert res.quality == pytest.approx(analyze_grasp(obj, g, mu=0.9).quality, rel=1e-12)
    assert np.isfinite(verify_icrs(obj, res, samples=5).worst_quality)
    assert dumps(res.to_dict(obj))  # serializes again


def test_min_quality_result_verifies_and_its_threshold_cannot_be_edited(good, capsys):
    """A result asked with --min-quality stores q = min_quality; lowering the threshold is refused."""
    tmp, _, data = good
    out = tmp / "minq.json"
    q = 0.4 * data["quality"]
    assert main(["solve", "paper_ex1", "--quiet", "--seed", "1", "--min-quality", repr(q), "--out", str(out)]) == 0
    rc, text, _ = run(capsys, ["verify", "paper_ex1", out, "--samples", "20"])
    assert_consistent(rc, text)
    d = json.loads(out.read_text())
    assert d["quality_threshold"] == pytest.approx(q, rel=1e-12)
    p = edited(tmp, d, "minq_lowered", lambda e: e.update(quality_threshold=0.5 * q, fraction=0.5 * q / e["quality"]))
    rc, text, err = run(capsys, ["verify", "paper_ex1", p, "--samples", "5"])
    assert rc == 2 and "quality_threshold" in err and len(err.strip().splitlines()) == 1


def _raised_just_above_the_worst(obj, result, samples):
    """``result`` with q raised to 0.05 % above the worst Q its regions reach (on verify's own grasps)."""
    worst = verify_icrs(obj, result, samples=samples, seed=0).worst_quality
    q = worst * (1 + DEFAULT.zone_rtol / 2)
    assert result.quality_threshold < worst < q < result.quality
    assert 0 < q - worst < DEFAULT.zone_rtol * q  # raised by less than zone_rtol · q
    return replace(result, quality_threshold=q, fraction=q / result.quality), worst


def test_verify_fails_when_q_raised_above_what_the_regions_reach_by_less_than_zone_rtol():
    """The allowance is min(slack of the result's zone tests, zone_rtol · q), not the max: on paper_ex1 (seed 0,
    fraction 0.5) it is about 8e-12, so a q 0.05 % above the worst Q of the regions is a violated guarantee
    (with the max, the allowance grew to zone_rtol · q = 1.4e-4 and the raised q passed)."""
    obj = load_object("paper_ex1")
    res = compute_icrs(obj, find_fc_grasp(obj, seed=0).grasp, fraction=0.5)
    raised, worst = _raised_just_above_the_worst(obj, res, 200)
    v = verify_icrs(obj, raised, samples=200, seed=0)
    assert v.worst_quality == worst and v.threshold == raised.quality_threshold
    assert not v.ok and v.failures >= 1 and v.verdict == "GUARANTEE VIOLATED"
    assert v.allowance < 1e-3 * (v.threshold - worst)  # far below the raise


def test_verify_of_a_file_with_q_consistently_raised_above_the_worst_grasp_exits_1(tmp_path, capsys):
    """Through the file: threshold and fraction raised together (so the reader accepts them), 0.05 % above the
    worst Q verify sees; verify must report the violation (exit 1), not absorb it in its allowance."""
    out_path = tmp_path / "seed0.json"
    assert main(["solve", "paper_ex1", "--quiet", "--seed", "0", "--out", str(out_path)]) == 0
    capsys.readouterr()
    data = json.loads(out_path.read_text())
    rc, text, _ = run(capsys, ["verify", "paper_ex1", out_path, "--samples", "50", "--json"])
    worst = json.loads(text)["worst_quality"]
    assert rc == 0 and data["quality_threshold"] < worst < data["quality"] / (1 + DEFAULT.zone_rtol)
    q = worst * (1 + DEFAULT.zone_rtol / 2)
    p = edited(tmp_path, data, "raised_to_worst", lambda d: d.update(quality_threshold=q, fraction=q / d["quality"]))
    rc, text, err = run(capsys, ["verify", "paper_ex1", p, "--samples", "50", "--json"])
    j = json.loads(text)
    assert rc == 1 and err == "" and j["ok"] is False and j["failures"] >= 1
    assert j["worst_quality"] == pytest.approx(worst, rel=1e-12) and j["threshold"] == pytest.approx(q, rel=1e-12)
    assert j["allowance"] < 1e-3 * (q - worst)


@pytest.mark.parametrize("factor", [0.8, 1 - 10 * DEFAULT.zone_rtol, 1.2])
def test_result_reader_refuses_a_quality_lowered_or_raised_away_from_the_recomputed_q0(good, factor):
    """Q0 is checked both ways: a file whose quality was lowered by 20 % (threshold and fraction untouched,
    so nothing else disagrees) is refused like a raised one, naming the field."""
    _, _, data = good
    d = dict(data, quality=data["quality"] * factor)
    assert d["quality_threshold"] <= d["quality"]  # only the check of quality against Q0 can refuse it
    with pytest.raises(InputError) as exc:
        icr_result_from_dict(d, load_object("paper_ex1"), "edited.json")
    assert exc.value.field == "quality" and "edited.json" in str(exc.value)


def _empty_region_result(tmp_path, capsys):
    out = tmp_path / "paper.json"
    rc, _, _ = run(capsys, ["solve", "paper_ex1", "--rule", "paper", "--fraction", "1", "--out", out, "--quiet"])
    assert rc == 0
    data = json.loads(out.read_text())
    empty = [c for c, r in enumerate(data["regions"]) if not r["indices"]]
    assert empty, "this grasp is expected to have empty paper-rule regions"
    return out, data, empty


def test_verify_reports_empty_regions_by_file_and_field(tmp_path, capsys):
    out, data, empty = _empty_region_result(tmp_path, capsys)
    rc, text, err = run(capsys, ["verify", "paper_ex1", out])
    assert rc == 0 and err == ""
    assert str(out) in text and all(f"regions[{c}]" for c in empty)
    assert f"{len(empty)} region" in text and "nothing to re-test" in text
    rc, text, _ = run(capsys, ["verify", "paper_ex1", out, "--json"])
    v = json.loads(text)
    assert rc == 0 and v["n_grasps"] == 0 and v["empty_regions"] == empty and v["ok"] is True


def test_verify_still_refuses_an_edited_empty_region_result(tmp_path, capsys):
    out, data, empty = _empty_region_result(tmp_path, capsys)
    data["quality_threshold"] *= 0.5
    out.write_text(json.dumps(data))
    rc, text, err = run(capsys, ["verify", "paper_ex1", out])
    assert rc == 2 and text == "" and len(err.strip().splitlines()) == 1
    assert str(out) in err and "quality_threshold" in err

