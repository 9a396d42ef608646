"""``benchmarks/path_stress.py --jsonl / --compare``: the per-frame records that let a change to
the wall stage be compared frame by frame with the code before it."""

from __future__ import annotations

import json


def test_records_match_the_printed_counts_and_compare_names_the_frames_that_moved(
        tmp_path, capsys, load_benchmark):
    ps = load_benchmark("path_stress")
    out = tmp_path / "run.jsonl"
    assert ps.main(["--n", "3", "--seed", "7", "--sets", "issue ranges", "--jsonl", str(out)]) == 0
    printed = capsys.readouterr().out
    recs = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["frame"] for r in recs] == [0, 1, 2]
    assert {r["set"] for r in recs} == {"issue ranges"} and {r["seed"] for r in recs} == {7}
    n_ok = sum(r["class"] == "ok" for r in recs)
    assert f"{n_ok:4d} ok" in printed  # the records are the frames the table counts
    for r in recs:
        if r["class"] == "raised":
            assert r["error"]
        else:  # a reading: its numbers and the errors the class was decided by
            assert r["delta_mm"] > 0 and r["downsample"] in (1, 2, 4)
            assert r["delta_std_mm"] > 0 and r["theta_std_deg"] > 0 and r["a_std_mm"] > 0
            assert isinstance(r["bend_cut"], bool)
            if r["class"] == "ok":
                assert r["delta_err_pct"] <= 9 and r["theta_err_deg"] <= 4.5
    assert not list(tmp_path.glob("*.tmp"))  # written under a temporary name, then renamed

    # an "old" run in which frame 1 had raised and frame 2 read another delta
    old = [dict(r) for r in recs]
    old[1] = {"set": "issue ranges", "seed": 7, "frame": 1, "class": "raised",
              "error": "NoVesselFound"}
    if "delta_mm" in old[2]:
        old[2]["delta_mm"] += 1.0
    # a record of an older tool, without the stated stds: the fields it has are compared
    for k in ("delta_std_mm", "theta_std_deg", "a_std_mm", "bend_cut"):
        old[0].pop(k, None)
    old_file = tmp_path / "old.jsonl"
    old_file.write_text("".join(json.dumps(r) + "\n" for r in old))
    ps.main(["--n", "3", "--seed", "7", "--sets", "issue ranges", "--compare", str(old_file)])
    printed = capsys.readouterr().out
    moved = recs[1]["class"] != "raised"
    assert f"{int(moved)} frames changed class" in printed
    if moved:
        assert f"raised -> {recs[1]['class']}: 1" in printed
        assert "issue ranges seed 7 #1: raised (NoVesselFound) ->" in printed
    if "delta_mm" in old[2]:
        assert "1 more kept it with other numbers" in printed
