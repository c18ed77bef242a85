"""studies/fit_progress.py: an evaluation's walked time counts every walk (trials x repeats), and a
run graded on new starts each generation gets each full generation's median and best."""
import json

from conftest import load_study


def test_walked_time_counts_trials_times_repeats_and_generations(tmp_path):
    mod = load_study("fit_progress")
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text(json.dumps({"episode": {"duration": 10.0, "warmup": 0.5, "trials": 2,
                                                          "repeats": 2, "fresh_starts": True},
                                              "popsize": 2, "command": "test"}))
    # the start design (no ask index), then two full generations and one partial
    rows = [{"id": 0, "ask_index": None, "survived": 0.5}] + \
           [{"id": k + 1, "ask_index": k, "survived": s} for k, s in enumerate((0.25, 0.75, 1.0, 0.5, 0.1))]
    with open(run / "evaluations.jsonl", "w") as f:
        for r in rows:
            f.write(json.dumps({**r, "design": {}, "total": 1.0, "status": "fell", "reason": "", "terms": {},
                                "wall_s": 1.0}) + "\n")
    p = mod.progress(run)
    assert p["trials"] == 4 and p["episode_s"] == 10.5
    assert p["walked_s"][:3] == [21.0, 10.5, 31.5]            # survived x 4 walks x 10.5 s
    assert [g["generation"] for g in p["generations"]] == [1, 2]      # generation 3 is not full
    assert p["generations"][0]["median_walked_s"] == 21.0 and p["generations"][1]["best_walked_s"] == 42.0


def test_a_run_graded_on_several_entries_gets_each_entrys_share_per_generation(tmp_path):
    mod = load_study("fit_progress")
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text(json.dumps({"episode": {"duration": 10.0, "trials": 1, "fresh_starts": True},
                                              "popsize": 2, "population": {"humans": [{}, {}]}}))

    def bodies(a, b):
        return [{"label": "flat", "status": a}, {"label": "slope", "status": b}]
    rows = [(None, "ok", bodies("ok", "ok")), (0, "fell", bodies("ok", "fell")), (1, "ok", bodies("ok", "ok"))]
    with open(run / "evaluations.jsonl", "w") as f:
        for i, (k, status, b) in enumerate(rows):
            f.write(json.dumps({"id": i, "ask_index": k, "survived": 1.0 if status == "ok" else 0.5, "design": {},
                                "total": 1.0, "status": status, "reason": "", "terms": {}, "wall_s": 1.0,
                                "bodies": b}) + "\n")
    p = mod.progress(run)
    g, = p["generations"]
    assert p["entries"] == 2 and g["walked_through_share"] == 0.5
    assert g["entries"] == {"flat": 1.0, "slope": 0.5}
    mod.plot(p, tmp_path / "p.png")
    assert (tmp_path / "p.png").stat().st_size > 0
