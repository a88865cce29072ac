"""cba.saved and CBALearner.load: a file never runs code, every bad field is a ValueError naming the file."""

from __future__ import annotations

import json
import math

import hypothesis.strategies as st
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from cba import CBALearner
from cba.saved import POLICY_CLASSES, policy_from_json, policy_to_json, software_versions, version_differences


def saved(tmp_path, policy="gmm", name="learner.json"):
    learner = CBALearner(policy, seed=1).fit([[0.0, 0.0], [0.2, 0.1], [5.0, 5.0], [5.1, 4.8]], [0, 0, 1, 1])
    return learner.save(tmp_path / name), learner


def tamper(path, edit):
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    return path.read_bytes()


# -- a file never names code --------------------------------------------------------------------

def hostile_policies(trace):
    """Policies that, under the loader before this version, ran a callable the file named: each
    writes ``trace`` if it is called."""
    writer = {"X": [[1.0]], "y": [1.0], "f": str(trace)}
    return [
        {"class": "sklearn.datasets.dump_svmlight_file", "params": writer},
        {"class": "sklearn.datasets._svmlight_format_io.dump_svmlight_file", "params": writer},
        {"class": "dump_svmlight_file", "params": writer},
        {"class": "sklearn.utils._testing.assert_run_python_script_without_output",
         "params": {"source_code": f"open({str(trace)!r}, 'w').write('ran')"}},
        {"class": "builtins.open", "params": {"file": str(trace), "mode": "w"}},
        {"class": "os.system", "params": {"command": f"touch {trace}"}},
        # a class from the table, with a parameter it does not have
        {"class": "RandomForestClassifier", "params": {"f": str(trace)}},
    ]


@pytest.mark.parametrize("index", range(7))
def test_a_saved_learner_that_names_code_runs_nothing(tmp_path, index):
    trace = tmp_path / "trace"
    path, _ = saved(tmp_path)
    policy = hostile_policies(trace)[index]
    before = tamper(path, lambda d: d["config"].update(policy=policy))
    with pytest.raises(ValueError, match=str(path)) as e:
        CBALearner.load(path)
    assert "config.policy" in str(e.value)
    assert not trace.exists(), "the file made the loader run code"
    assert path.read_bytes() == before


def test_the_table_is_the_whole_list():
    assert "GaussianMixtureClassifier" in POLICY_CLASSES and "RandomForestClassifier" in POLICY_CLASSES
    for name, cls in POLICY_CLASSES.items():
        assert cls.__name__ == name and hasattr(cls(), "get_params")


@pytest.mark.parametrize("name", sorted(POLICY_CLASSES))
def test_every_class_of_the_table_saves_and_loads(tmp_path, name):
    params = {"random_state": 3} if "random_state" in POLICY_CLASSES[name]().get_params() else {}
    policy = POLICY_CLASSES[name](**params)
    spec = policy_to_json(policy)
    assert spec["class"] == name
    back = policy_from_json(json.loads(json.dumps(spec)))
    assert type(back) is type(policy) and policy_to_json(back) == spec


def test_old_files_with_the_real_module_path_still_load(tmp_path):
    path, learner = saved(tmp_path, POLICY_CLASSES["RandomForestClassifier"](n_estimators=5, random_state=0))
    tamper(path, lambda d: d["config"]["policy"].update({"class": "sklearn.ensemble._forest.RandomForestClassifier"}))
    assert CBALearner.load(path).decide([5.0, 5.0]) == learner.decide([5.0, 5.0])
    tamper(path, lambda d: d["config"]["policy"].update({"class": "sklearn.svm.RandomForestClassifier"}))
    with pytest.raises(ValueError, match="unknown policy class 'sklearn.svm.RandomForestClassifier'"):
        CBALearner.load(path)


@pytest.mark.parametrize("params, message", [
    ({"n_estimators": "x"}, "n_estimators"),
    ({"n_estimators": -3}, "n_estimators"),
    ({"criterion": "no-such"}, "criterion"),
])
def test_parameters_are_checked_against_the_class(tmp_path, params, message):
    path, _ = saved(tmp_path)
    tamper(path, lambda d: d["config"].update(policy={"class": "RandomForestClassifier", "params": params}))
    with pytest.raises(ValueError, match=f"{path}: config.policy.params.*{message}"):
        CBALearner.load(path)


@pytest.mark.parametrize("params, field", [
    ({"max_components": 0}, "max_components"),
    ({"max_components": True}, "max_components"),
    ({"reg_covar": -1}, "reg_covar"),
    ({"search": "yes"}, "search"),
    ({"start_components": {"0": -2}}, "start_components.0"),
    ({"start_components": {"a": 2}}, "start_components"),
    ({"random_state": -1}, "random_state"),
    ({"bic_penalty": 0}, "bic_penalty"),
    ({"bic_penalty": "x"}, "bic_penalty"),
    ({"class_prior": "balanced"}, "class_prior"),
    ({"class_prior": 1}, "class_prior"),
])
def test_gmm_parameters_are_checked(tmp_path, params, field):
    path, _ = saved(tmp_path)
    tamper(path, lambda d: d["config"].update(policy={"class": "GaussianMixtureClassifier", "params": params}))
    with pytest.raises(ValueError, match=f"{path}: config.policy.params.*{field}"):
        CBALearner.load(path)


def test_saving_a_policy_outside_the_table_is_refused(tmp_path):
    from sklearn.ensemble import BaggingClassifier

    with pytest.raises(ValueError, match="may name one of"):
        CBALearner(BaggingClassifier()).fit([[0.0], [1.0]], [0, 1]).save(tmp_path / "x.json")


# -- bad values: one ValueError naming the file and the field -----------------------------------

@pytest.mark.parametrize("edit, field", [
    (lambda d: d["demonstrations"][1].pop("action"), r"demonstrations\[1\]: missing action"),
    (lambda d: d["demonstrations"][0].update(action=1.7), r"demonstrations\[0\].action"),
    (lambda d: d["demonstrations"][0].update(action=True), r"demonstrations\[0\].action"),
    (lambda d: d["demonstrations"][0].update(state=[1.0]), r"demonstrations\[0\].state"),
    (lambda d: d["demonstrations"][2].update(state=["a", 1]), r"demonstrations\[2\].state"),
    (lambda d: d["demonstrations"][0].update(source="hacked"), r"demonstrations\[0\].source"),
    (lambda d: d["demonstrations"][0].update(step=-1), r"demonstrations\[0\].step"),
    (lambda d: d.update(demonstrations={"a": 1}), "demonstrations"),
    (lambda d: d["model"].update(trained_on=-1), "model.trained_on"),
    (lambda d: d["model"].update(trained_on=99), "model.trained_on"),
    (lambda d: d["model"].update(trained_on=2.5), "model.trained_on"),
    (lambda d: d["model"].update(components="x"), "model.components"),
    (lambda d: d.update(model=[1]), "model"),
    (lambda d: d.update(timestep=-5), "timestep"),
    (lambda d: d.update(version=True), "version"),
    (lambda d: d.update(version=2), "version"),
    (lambda d: d.update(config=[]), "config"),
    (lambda d: d["config"].update(holdout="x"), "holdout"),
    (lambda d: d["config"].update(confidence_std="x"), "confidence_std"),
    (lambda d: d["config"].update(confidence_std=None), "confidence_std"),
    (lambda d: d["config"].update(confidence_weight=0), "confidence_weight"),
    (lambda d: d["config"].update(seed="x"), "seed"),
    (lambda d: d["config"].update(seed=-1), "seed"),
    (lambda d: d["config"].update(method=["cba"]), "method"),
    (lambda d: d["config"].update(method="nope"), "method"),
    (lambda d: d["config"].update(autonomy=2), "autonomy"),
    (lambda d: d["config"].update(retrain_every=0), "retrain_every"),
    (lambda d: d["config"].update(n_features="x"), "n_features"),
    (lambda d: d["config"].update(actions="ab"), "actions"),
    (lambda d: d["config"].update(auto_retrain="no"), "auto_retrain"),
    (lambda d: d["config"].update(distance_factor=-1), "distance_factor"),
])
def test_a_bad_field_is_a_value_error_naming_file_and_field(tmp_path, edit, field):
    path, _ = saved(tmp_path)
    before = tamper(path, edit)
    with pytest.raises(ValueError, match=f"^{path}: .*{field}"):
        CBALearner.load(path)
    assert path.read_bytes() == before


@pytest.mark.parametrize("text, message", [
    ('{"format": "cba-learner", "version": 1, "model": {"trained_on": Infinity}, "config": {}, '
     '"demonstrations": []}', "non-finite number Infinity"),
    ("[" * 100_000, "nested too deeply|not a saved learner"),
    ("\xff\xfe", "not UTF-8"),
    ('{"format": "cba-learner",\n "version": 1,\n oops}', r":3: not a saved learner"),
])
def test_files_that_broke_the_loader_before(tmp_path, text, message):
    path = tmp_path / "bad.json"
    path.write_bytes(text.encode("latin-1"))
    with pytest.raises(ValueError, match=message):
        CBALearner.load(path)


def test_a_folder_or_an_endless_file_is_refused(tmp_path):
    with pytest.raises(ValueError, match="is a folder"):
        CBALearner.load(tmp_path)
    with pytest.raises(ValueError, match="larger than"):
        CBALearner.load("/dev/zero")


def test_a_failed_restore_leaves_the_learner_as_it_was(tmp_path):
    path, learner = saved(tmp_path)
    tamper(path, lambda d: d["demonstrations"][3].update(action="x"))
    before = learner.to_dict()
    with pytest.raises(ValueError, match=r"demonstrations\[3\]"):
        learner.restore(path)
    assert learner.to_dict() == before


def test_saved_learners_are_stamped_with_versions(tmp_path):
    path, _ = saved(tmp_path)
    data = json.loads(path.read_text())
    assert data["versions"] == software_versions()
    assert set(data["versions"]) == {"cba-teach", "numpy", "scikit-learn", "python"}
    assert version_differences(data["versions"]) == []
    assert version_differences({**data["versions"], "numpy": "0.0.1"}) == [f"numpy 0.0.1 (here {np.__version__})"]


# -- bad values the learner took silently before ----------------------------------------------

def test_huge_states_are_refused_instead_of_giving_nan():
    learner = CBALearner().fit([[0.0, 1.0], [1.0, 0.0], [5.0, 5.0], [6.0, 5.0]], [0, 0, 1, 1])
    for bad in ([1e200, 0.0], [0.0, -1e308], [1e39, 0.0], [0.0, 1.1e30]):  # 1e39: inf as a float32
        with pytest.raises(ValueError, match=r"within \+-1e\+30"):
            learner.decide(bad)
    d = learner.decide([1e30, -1e30])  # the largest states taken give finite numbers
    assert math.isfinite(d.confidence) and math.isfinite(d.distance)


@pytest.mark.parametrize("policy", ["extra-trees", "gmm"])
def test_a_state_too_large_for_the_classifier_is_refused_and_the_learner_goes_on(policy):
    learner = CBALearner(policy, seed=0)
    with pytest.raises(ValueError, match=r"within \+-1e\+30"):
        learner.fit([[1e39, 0.0], [0.0, 1.0], [1.0, 1.0], [2.0, 2.0]], [0, 1, 0, 1])
    assert learner.demonstrations == ()
    learner.fit([[1e29, 0.0], [0.0, 1.0], [1.0, 1.0], [2.0, 2.0]], [0, 1, 0, 1])
    assert learner.trained_on == 4


@pytest.mark.parametrize("call, message", [
    (lambda l: l.retrain(-1), r"retrain\(upto\) must be an integer in \[0, 4\]"),
    (lambda l: l.retrain(5), r"retrain\(upto\)"),
    (lambda l: l.retrain(1.5), r"retrain\(upto\)"),
    (lambda l: l.sync_model(-2), r"sync_model\(trained_on\)"),
    (lambda l: l.sync_model(True), r"sync_model\(trained_on\)"),
    (lambda l: l.retrain(components={"0": 0}), r"components"),
])
def test_counts_are_not_python_slices(call, message):
    learner = CBALearner().fit([[0.0], [1.0], [5.0], [6.0]], [0, 0, 1, 1])
    with pytest.raises(ValueError, match=message):
        call(learner)
    assert learner.trained_on == 4


def test_fitting_nothing_is_an_error():
    with pytest.raises(ValueError, match="at least one demonstration"):
        CBALearner().fit(np.zeros((0, 2)), [])


@pytest.mark.parametrize("options, message", [
    (dict(confidence_std=math.nan), "confidence_std"),
    (dict(confidence_std="x"), "confidence_std"),
    (dict(confidence_weight=0), "confidence_weight"),
    (dict(confidence_weight=math.inf), "confidence_weight"),
    (dict(confidence_weight="x"), "confidence_weight"),
    (dict(confidence_weight=2.0), "confidence_weight is the weight of confidence='multiple-net'"),
    (dict(holdout="x"), "holdout"),
    (dict(seed="x"), "seed"),
    (dict(seed=-1), "seed"),
    (dict(seed=1.5), "seed"),
    (dict(distance_factor=math.inf), "distance_factor"),
])
def test_options_name_themselves(options, message):
    with pytest.raises(ValueError, match=message):
        CBALearner(**options)


# -- property: any JSON value in any field ends in a learner or a ValueError naming the file -------

def _paths(value, prefix=()):
    yield prefix
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value[:3]):
            yield from _paths(v, prefix + (i,))


JSON = st.recursive(st.none() | st.booleans() | st.integers(-10**20, 10**20) | st.floats(allow_nan=True)
                    | st.text(max_size=8), lambda inner: st.lists(inner, max_size=3)
                    | st.dictionaries(st.text(max_size=5), inner, max_size=3), max_leaves=6)


@pytest.fixture(scope="module")
def real_file(tmp_path_factory):
    path, _ = saved(tmp_path_factory.mktemp("saved"))
    data = json.loads(path.read_text())
    return data, [p for p in _paths(data) if p]


@settings(max_examples=int(__import__("os").environ.get("FUZZ", 150)), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_value_in_any_field_loads_or_names_the_file(tmp_path, real_file, data):
    original, paths = real_file
    doc = json.loads(json.dumps(original))
    where = data.draw(st.sampled_from(paths))
    value = data.draw(JSON)
    target = doc
    for k in where[:-1]:
        target = target[k]
    target[where[-1]] = value
    path = tmp_path / "fuzz.json"
    path.write_text(json.dumps(doc))
    before = path.read_bytes()
    try:
        learner = CBALearner.load(path)
    except ValueError as e:
        assert str(path) in str(e)
    else:
        assert learner.demonstrations  # a valid learner: it decides
        learner.decide(learner.demonstrations[0].state)
    assert path.read_bytes() == before


@settings(max_examples=int(__import__("os").environ.get("FUZZ", 100)), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(blob=st.binary(max_size=300))
def test_any_bytes_load_or_name_the_file(tmp_path, blob):
    path = tmp_path / "bytes.json"
    path.write_bytes(blob)
    with pytest.raises(ValueError, match=str(path)):
        CBALearner.load(path)
    assert path.read_bytes() == blob


@pytest.mark.parametrize("params, words", [
    ({"hidden_layer_sizes": [10**12]}, "integers of at most 100000"),
    ({"hidden_layer_sizes": [5000, 5000]}, "a product of at most"),
    ({"max_iter": 10**9}, "integers of at most"),
    ({"random_state": -1}, "random_state"),
])
def test_a_file_may_not_ask_for_an_absurd_model(tmp_path, params, words):
    path, _ = saved(tmp_path)
    tamper(path, lambda d: d["config"].update(policy={"class": "MLPClassifier", "params": params}))
    with pytest.raises(ValueError, match=f"{path}: config.policy.params.*{words}"):
        CBALearner.load(path)


@pytest.mark.parametrize("edit, words", [
    (lambda d: d["config"].update(holdout=10**400), "holdout"),
    (lambda d: d["demonstrations"][0].update(state=[10**400, 0.0]), r"demonstrations\[0\].state"),
    (lambda d: d["demonstrations"][0].update(action=2**70), r"demonstrations\[0\].action"),
])
def test_integers_too_large_for_a_float_name_the_field(tmp_path, edit, words):
    path, _ = saved(tmp_path)
    tamper(path, edit)
    with pytest.raises(ValueError, match=f"{path}: .*{words}"):
        CBALearner.load(path)


def test_a_saved_one_against_one_svm_is_a_value_error_when_loaded():
    rng = np.random.default_rng(0)
    data = CBALearner("svm-rbf").fit(rng.normal(size=(30, 2)), rng.integers(0, 3, 30)).to_dict()
    data["config"]["policy"] = {"class": "SVC", "params": {"decision_function_shape": "ovo"}}
    with pytest.raises(ValueError, match="decision_function_shape='ovo'"):
        CBALearner.load(data)


def test_a_gmm_with_equal_class_priors_saves_and_loads_as_it_decided(tmp_path):
    from cba.classifiers import GaussianMixtureClassifier

    rng = np.random.default_rng(1)
    X = np.r_[rng.normal(0, 1, (90, 2)), rng.normal(2, 0.5, (10, 2))]
    y = np.r_[np.zeros(90, int), np.ones(10, int)]
    learner = CBALearner(GaussianMixtureClassifier(class_prior="uniform"), seed=0).fit(X, y)
    learner.save(tmp_path / "u.json")
    back = CBALearner.load(tmp_path / "u.json")
    assert back.options.policy.get_params()["class_prior"] == "uniform"
    Q = rng.normal(1, 1, (20, 2))
    assert [back.decide(q) for q in Q] == [learner.decide(q) for q in Q]
