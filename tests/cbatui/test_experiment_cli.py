"""`cbatui experiment`: options, errors, the JSON it writes, and a smoke test on the real highway."""

from __future__ import annotations

import json

import pytest

from cbatui.cli import main

SOURCES = ("initial", "requested", "corrective", "teacher")
TINY = ["--initial-demos", "40", "--eval-every", "20", "--eval-steps", "60", "--max-demos", "80",
        "--max-steps", "200", "--quiet-decisions", "40", "--no-progress"]


def _check_result(result, methods, seeds, cfg):
    """What the JSON must hold, and that its numbers are computed (they agree with each other)."""
    assert result["schema"] == "cba-experiment/1"
    assert result["methods"] == methods and result["seeds"] == seeds
    assert set(result["summary"]["methods"]) == set(methods)
    assert result["command"].startswith("cbatui experiment --method")
    assert [t["seed"] for t in result["teacher"]] == seeds
    for t in result["teacher"]:
        assert sum(t["evaluation"]["lane_preference"]) == pytest.approx(1.0)
    n_ce_s = len(cfg["ce_s_thresholds"]) if "ce_s" in methods else 0
    assert len(result["runs"]) == len(seeds) * (len(methods) - ("ce_s" in methods) + n_ce_s)
    for r in result["runs"]:
        d = r["demonstrations"]
        assert sum(d[k] for k in SOURCES) == d["total"]
        assert d["initial"] == cfg["initial_demos"]
        assert d["total"] <= cfg["max_demos"] and r["training"]["steps"] <= cfg["max_steps"]
        assert r["cap_hit"] == (r["stopped"] in ("max_demos", "max_steps"))
        tl = r["timeline"]
        for k in SOURCES:
            assert sum(tl[k]) == d[k]
        assert sum(tl["collision_events"]) == r["training"]["collisions"] + r["initial"]["collisions"]
        assert sum(tl["collision_steps"]) == r["training"]["collision_steps"] + r["initial"]["collision_steps"]
        assert r["evaluations"][0]["demonstrations"] == cfg["initial_demos"]
        assert r["evaluations"][-1]["demonstrations"] == d["total"]
        for e in r["evaluations"]:
            assert sum(e["lane_preference"]) == pytest.approx(1.0)
            assert 0.0 <= e["collision_percent"] <= 100.0
            # the percentage is a count of timesteps out of eval_steps
            assert (e["collision_percent"] * cfg["eval_steps"] / 100.0) == pytest.approx(
                round(e["collision_percent"] * cfg["eval_steps"] / 100.0))
            assert 0.0 <= e["tv_distance"] <= 1.0
        assert r["final"]["collision_percent"] == r["evaluations"][-1]["collision_percent"]
        assert r["wall_time_s"] > 0


def test_toy_run_writes_json_plots_and_summary(tmp_path, capsys):
    out = tmp_path / "r.json"
    rc = main(["experiment", "--domain", "toy", "--method", "ce_s,cba,hg-dagger", "--seeds", "0-1",
               "--ce-s-thresholds", "0.8,0.99", "--workers", "1", "--json", str(out), "--plots",
               str(tmp_path / "p"), *TINY])
    assert rc == 0
    text = capsys.readouterr().out
    for name in ("ce_s@", "cba", "hg-dagger", "teacher", "ce_s sweep", "mean±std over 2 seeds", "wrote"):
        assert name in text
    result = json.loads(out.read_text())
    _check_result(result, ["ce_s", "cba", "hg-dagger"], [0, 1], result["config"])
    assert result["config"]["max_demos"] == 80 and result["config"]["eval_steps"] == 60
    assert sorted(p.name for p in (tmp_path / "p").iterdir()) == [
        "figure8_seed0.png", "figure8_seed1.png", "figure9_seed0.png", "figure9_seed1.png"]


def test_progress_line_goes_to_stderr(capsys):
    rc = main(["experiment", "--domain", "toy", "--method", "cd", "--workers", "1", *TINY[:-1]])
    assert rc == 0
    err = capsys.readouterr().err
    assert "1/2 runs" in err and "2/2 runs" in err


@pytest.mark.parametrize("argv, message", [
    (["--method", "nope"], "unknown method"),
    (["--seeds", "x"], "seeds must look like"),
    (["--ce-s-thresholds", "a,b"], "--ce-s-thresholds"),
    (["--discrete-features", "lane"], "--discrete-features"),
    (["--discrete-features", "7"], "--discrete-features must be distinct state columns"),
    (["--class-prior", "uniform", "--policy", "extra-trees"], "--class-prior 'uniform' is the pooled GMM's option"),
    (["--workers", "0"], "--workers"),
    (["--distance-factor", "-1"], "--distance-factor must be a number >= 0"),
    (["--holdout", "half"], "holdout must be a number in (0, 1) or 'out-of-bag', got 'half'"),
    (["--holdout", "out-of-bag"], "holdout='out-of-bag' needs a forest with out-of-bag confidence"),  # policy gmm
    (["--max-demos", "10"], "--max-demos (10) must be >= initial_demos"),
    (["--confidence", "sure"], "--confidence must be one of"),
    (["--confidence-weight", "0"], "--confidence-weight must be a finite number > 0, got 0.0"),
    (["--confidence-weight", "2"], "--confidence-weight is the weight of confidence 'multiple-net'"),
    (["--json", "/dev/null/r.json"], "/dev/null is a file, not a folder"),
    (["--teacher-inconsistency", "2"], "ToyDriver: inconsistency must be in [0, 1], got 2.0"),
    (["--teacher-inconsistency", "nan"], "ToyDriver: inconsistency must be in [0, 1], got nan"),
])
def test_bad_options_are_one_line_errors(argv, message, capsys):
    rc = main(["experiment", "--domain", "toy", *TINY, *argv])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith("cbatui: error:") and message in err
    assert "Traceback" not in err


def test_distance_factor_reaches_the_runs(tmp_path):
    """`--distance-factor` sets CE's tau_dist factor for the methods that ask; 3 (the paper's) if not given."""
    for argv, factor in (([], 3.0), (["--distance-factor", "10"], 10.0)):
        out = tmp_path / "new" / f"r{factor}.json"  # --json makes its folder, as in the README's command
        assert main(["experiment", "--domain", "toy", "--method", "cba", "--workers", "1", "--json", str(out),
                     *TINY, *argv]) == 0
        result = json.loads(out.read_text())
        assert result["config"]["distance_factor"] == factor
        assert f"--distance-factor {factor}" in result["command"]


def _options_of_each_method(tmp_path, monkeypatch, *argv):
    """Run ce_m, cd and cba on the toy road with ``argv``; each method's learner options, and the JSON."""
    from experiments.section6 import runner

    seen = {}
    real = runner.learner_options
    monkeypatch.setattr(runner, "learner_options",
                        lambda method, config, threshold=None: seen.setdefault(method, real(method, config, threshold)))
    out = tmp_path / "r.json"
    assert main(["experiment", "--domain", "toy", "--method", "ce_m,cd,cba", "--workers", "1", "--json", str(out),
                 *argv, *TINY]) == 0
    return seen, json.loads(out.read_text())


def test_holdout_reaches_the_learners_of_the_methods_that_ask(tmp_path, monkeypatch):
    """`--holdout out-of-bag` (a forest only): CE_M's and CBA's learners set their thresholds so;
    the others never use them. In the JSON config and the command."""
    seen, result = _options_of_each_method(tmp_path, monkeypatch, "--policy", "extra-trees", "--holdout", "out-of-bag")
    assert seen["ce_m"]["holdout"] == seen["cba"]["holdout"] == "out-of-bag" and "holdout" not in seen["cd"]
    assert result["config"]["holdout"] == "out-of-bag" and "--holdout out-of-bag" in result["command"]
    assert result["config"]["policy"] == "extra-trees"


def test_the_confidence_rule_reaches_the_learners_of_the_methods_that_ask(tmp_path, monkeypatch):
    """`--confidence multiple-net --confidence-weight 2`: CE_M's and CBA's learners; the others set none."""
    seen, result = _options_of_each_method(tmp_path, monkeypatch, "--confidence", "multiple-net",
                                           "--confidence-weight", "2")
    for method in ("ce_m", "cba"):
        assert (seen[method]["confidence"], seen[method]["confidence_weight"]) == ("multiple-net", 2.0)
    assert "confidence" not in seen["cd"]
    assert (result["config"]["confidence"], result["config"]["confidence_weight"]) == ("multiple-net", 2.0)
    assert "--confidence multiple-net --confidence-weight 2.0" in result["command"]


def test_help_lists_the_methods(capsys):
    with pytest.raises(SystemExit):
        main(["experiment", "--help"])
    out = capsys.readouterr().out
    for word in ("--method", "--seeds", "--json", "--plots", "--policy", "--max-demos", "--max-steps", "--eval-steps"):
        assert word in out


@pytest.mark.slow
def test_smoke_every_method_on_the_real_highway(tmp_path):
    """The CI smoke test: every method, one seed, a tiny configuration on cba/PaperHighway-v0."""
    out = tmp_path / "r.json"
    rc = main(["experiment", "--method", "all", "--seeds", "0", "--max-demos", "330", "--max-steps", "300",
               "--eval-steps", "100", "--ce-s-thresholds", "0.9", "--quiet-decisions", "100", "--workers", "2",
               "--no-progress", "--json", str(out)])
    assert rc == 0
    result = json.loads(out.read_text())
    from experiments.section6 import METHOD_NAMES

    _check_result(result, list(METHOD_NAMES), [0], result["config"])
    # every method starts from the same 300 teacher demonstrations, so the first evaluation is shared
    firsts = {json.dumps(r["evaluations"][0]["lane_preference"]) for r in result["runs"]}
    assert len(firsts) == 1


def _config_and_domain(monkeypatch, argv):
    """The `ExperimentConfig` and `Domain` that ``cbatui experiment ARGV`` would run (nothing runs)."""
    import experiments.section6

    class Stop(Exception):
        pass

    seen = []

    def fake(methods, seeds, config, *, domain, workers, progress, record_dir=None):
        seen.append((config, domain))
        raise Stop

    monkeypatch.setattr(experiments.section6, "run_experiment", fake)
    with pytest.raises(Stop):
        main(["experiment", "--method", "cba", *TINY, *argv])
    return seen[-1]


def test_driver_option_reaches_the_teacher(monkeypatch):
    """``--driver feature`` reaches the config (recorded in the JSON), the domain, and its driver."""
    from wrappers.highway import FeatureDriver, ScriptedDriver

    for argv, name, cls in (([], "feature", FeatureDriver), (["--driver", "planner"], "planner", ScriptedDriver)):
        config, domain = _config_and_domain(monkeypatch, argv)
        assert config.driver == domain.driver == name and config.to_dict()["driver"] == name
        assert type(domain.make_driver(0)) is cls


def test_driver_option_rejects_the_toy_domain_and_unknown_names(capsys):
    assert main(["experiment", "--domain", "toy", "--driver", "feature", *TINY]) == 2
    assert "toy domain" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["experiment", "--driver", "person", *TINY])


@pytest.mark.slow
def test_experiment_export_writes_one_dataset_per_run(tmp_path, capsys, monkeypatch):
    minari = pytest.importorskip("minari")
    from cbatui.cli import main
    from wrappers.replay import check_recording

    argv = ["experiment", "--method", "cd,cba,dagger", "--seeds", "0", "--initial-demos", "30", "--eval-every", "20",
            "--eval-steps", "50", "--max-demos", "60", "--max-steps", "200", "--no-progress", "--workers", "1",
            "--export", str(tmp_path)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "wrote dataset cba/highway-cd-s0-v0" in out and "wrote dataset cba/highway-cba-s0-v0" in out
    assert "dagger" not in out.split("wrote dataset", 1)[1]
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    for name in ("cd", "cba"):
        assert minari.load_dataset(f"cba/highway-{name}-s0-v0").total_steps > 0
        assert check_recording(tmp_path / "recordings" / f"{name}-s0.jsonl").mismatches == 0
    assert main(argv) == 2  # the recordings folder is taken
    assert "already holds recordings" in capsys.readouterr().err
    # a folder holding datasets (another run's, or one cbatui export wrote) is refused too, before the
    # run: the datasets are never replaced
    other = tmp_path / "other"
    (other / "cba" / "highway-cba-s0-v0").mkdir(parents=True)
    assert main([*argv[:-1], str(other)]) == 2
    assert capsys.readouterr().err.strip() == f"cbatui: error: --export: {other / 'cba'} already holds datasets; " \
                                              f"choose another folder"
    assert main(["experiment", "--method", "dagger", "--export", str(tmp_path / "d"), *TINY]) == 2
    assert "DAgger runs do not record" in capsys.readouterr().err and not (tmp_path / "d").exists()


def test_features_option_reaches_the_env_and_the_command(monkeypatch, capsys):
    """``--features ahead`` becomes the highway's config (the runs' envs, their evaluations, the JSON's
    config) and is spelled out in the recorded command; the paper's ``nearest`` adds no env setting."""
    for argv, env in (([], {}), (["--features", "ahead"], {"features": "ahead"})):
        config, domain = _config_and_domain(monkeypatch, argv)
        assert config.env_kwargs == domain.env_kwargs == env and config.to_dict()["env_kwargs"] == env
    assert domain.make_env().unwrapped.config["features"] == "ahead"
    from cbatui.cli import build_parser
    from cbatui.cmd_experiment import _command

    assert "--features ahead" in _command(build_parser().parse_args(["experiment", "--features", "ahead"]))
    assert "--features nearest" in _command(build_parser().parse_args(["experiment"]))
    assert main(["experiment", "--domain", "toy", "--features", "ahead", *TINY]) == 2
    assert "--features is the highway's setting" in capsys.readouterr().err


def test_output_paths_are_made_or_refused_before_the_run(tmp_path, capsys, monkeypatch):
    """--json's and --plots' folders are made when they are checked, so one that cannot be made (a
    name too long for the file system) is a line before the run, not the loss of its results after."""
    long = tmp_path / ("a" * 300)
    for argv in (["--json", str(long / "x.json")], ["--plots", str(long)]):
        assert main(["experiment", "--domain", "toy", *TINY, *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"cbatui: error: {argv[0]}: cannot") and "File name too long" in err
    for flag in ("--json", "--plots", "--export"):
        assert main(["experiment", "--domain", "toy", *TINY, flag, ""]) == 2
        assert capsys.readouterr().err.strip().startswith(f"cbatui: error: {flag} needs a ")
    assert main(["experiment", "--domain", "toy", *TINY, "--json", str(tmp_path / "new" / "r.json")]) == 0
    assert json.loads((tmp_path / "new" / "r.json").read_text())["schema"] == "cba-experiment/1"


def test_results_that_cannot_be_written_at_the_end_are_kept_elsewhere(tmp_path, capsys, monkeypatch):
    import tempfile

    from cbatui import cmd_experiment

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    original = cmd_experiment.os.makedirs

    def fail(path, *a, **k):  # the disk went away after the check
        if str(path).startswith(str(tmp_path / "gone")):
            raise OSError(28, "No space left on device")
        return original(path, *a, **k)

    (tmp_path / "gone").mkdir()
    monkeypatch.setattr(cmd_experiment.os, "makedirs", fail)
    assert main(["experiment", "--domain", "toy", *TINY, "--json", str(tmp_path / "gone" / "r.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"cbatui: error: --json: cannot write {tmp_path / 'gone' / 'r.json'}: No space left")
    kept = err.rsplit("the results are in ", 1)[1]
    assert json.loads(open(kept).read())["schema"] == "cba-experiment/1"


def test_config_errors_name_the_option(capsys):
    assert main(["experiment", "--domain", "toy", *TINY[:-1], "--max-demos", "0", "--no-progress"]) == 2
    assert "--max-demos must be an integer >= 1" in capsys.readouterr().err
