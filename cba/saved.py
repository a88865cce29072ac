"""What a saved learner (or a recording's ``learner`` header) may name and hold, checked before use.

A file never names code. It chooses a policy from `POLICY_CLASSES`, a table in this module: one
of the built-in names (`cba.CLASSIFIER_NAMES`: ``"gmm"``, ``"random-forest"``, ``"extra-trees"``, ...), or
``{"class": NAME, "params": {...}}`` where NAME is a key of `POLICY_CLASSES` (a scikit-learn
classifier or `GaussianMixtureClassifier`) and every parameter is one of that class's
``get_params()`` keys with a plain JSON value. Nothing read from a file is imported, looked up
on a module or called by name. Every other field is checked for its type and range here, so a
bad file ends in a `ValueError` that names the file and the field, never in another exception.

Example:
    >>> policy_from_json({"class": "RandomForestClassifier", "params": {"n_estimators": 5}}, "x.json")
    RandomForestClassifier(n_estimators=5)
    >>> policy_from_json({"class": "os.system", "params": {}}, "x.json")
    Traceback (most recent call last):
    ...
    ValueError: x.json: config.policy.class: unknown policy class 'os.system'; a file may name one of ...
"""

from __future__ import annotations

import functools
import json
import math
import platform
import re
from pathlib import Path

from .options import CLASSIFIER_NAMES
from .records import MAX_ABS_STATE, SOURCES
from .records import is_integer as _int, is_real as _real

__all__ = ["POLICY_CLASSES", "policy_classes", "reject_constant", "MAX_FILE_BYTES", "policy_to_json", "policy_from_json", "check_saved_learner",
           "check_demonstrations", "check_model_info", "read_json_file", "software_versions", "version_differences"]

#: A saved learner larger than this is refused (it would be read into memory whole).
MAX_FILE_BYTES = 256 * 2**20


@functools.cache
def policy_classes() -> dict:
    """`POLICY_CLASSES`, built on first use (importing scikit-learn's estimators takes a second)."""
    from sklearn.ensemble import ExtraTreesClassifier, GradientBoostingClassifier, RandomForestClassifier
    from sklearn.linear_model import LogisticRegression
    from sklearn.naive_bayes import GaussianNB
    from sklearn.neighbors import KNeighborsClassifier
    from sklearn.neural_network import MLPClassifier
    from sklearn.svm import SVC
    from sklearn.tree import DecisionTreeClassifier

    from .classifiers import CellGaussianMixtureClassifier, GaussianMixtureClassifier

    classes = (GaussianMixtureClassifier, CellGaussianMixtureClassifier, DecisionTreeClassifier, ExtraTreesClassifier, GradientBoostingClassifier,
               RandomForestClassifier, KNeighborsClassifier, LogisticRegression, GaussianNB, MLPClassifier, SVC)
    return {cls.__name__: cls for cls in classes}


def __getattr__(name):
    if name == "POLICY_CLASSES":
        #: The classes a file may name as its policy, by class name (the whole list: nothing else is made).
        return policy_classes()
    raise AttributeError(f"module 'cba.saved' has no attribute {name!r}")


class _Invalid(ValueError):
    """A field's value is wrong; `where` is the JSON path (``demonstrations[3].action``)."""

    def __init__(self, where, what):
        super().__init__(f"{where}: {what}" if where else what)


def _is_json(value, depth=0) -> bool:
    if depth > 20:
        return False
    if value is None or isinstance(value, (bool, str)):
        return True
    if isinstance(value, (int, float)):
        return not isinstance(value, float) or math.isfinite(value)
    if isinstance(value, list):
        return all(_is_json(v, depth + 1) for v in value)
    if isinstance(value, dict):
        return all(isinstance(k, str) and _is_json(v, depth + 1) for k, v in value.items())
    return False


def _plain(value):
    """Tuples as lists, dict keys as strings (what JSON makes of them) and numpy scalars as Python
    numbers (``n_neighbors=np.int64(3)``); other values as they are."""
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if type(value).__module__ == "numpy" and getattr(value, "ndim", None) == 0:  # a numpy scalar
        return value.item()
    return value


def _class_of(name, where):
    if not isinstance(name, str):
        raise _Invalid(where, f"a policy class must be a name, got {name!r}")
    cls = policy_classes().get(name)
    if cls is None:
        # files written before version 0.2 gave the module path; accept it only when it is that
        # class's real module path (a string comparison: nothing is imported)
        module, _, short = name.rpartition(".")
        cls = policy_classes().get(short)
        if cls is None or module not in (cls.__module__, cls.__module__.rsplit(".", 1)[0]):
            raise _Invalid(where, f"unknown policy class {name!r}; a file may name one of "
                                  f"{', '.join(sorted(policy_classes()))}")
    return cls


def policy_to_json(policy):
    """The JSON form of a policy: its name, or ``{"class": NAME, "params": {...}}``.

    Raises:
        ValueError: a policy a file could not name (a class outside `POLICY_CLASSES`, a pipeline,
            or parameters that are not plain JSON values).

    Example:
        >>> from sklearn.svm import SVC
        >>> policy_to_json(SVC(C=2.0))["class"]
        'SVC'
    """
    if isinstance(policy, str):
        return policy
    from .classifiers import SklearnConfidenceClassifier

    if isinstance(policy, SklearnConfidenceClassifier) and policy.out_of_bag is not False:
        from .options import OUT_OF_BAG_POLICIES

        names = ", ".join(repr(n) for n in OUT_OF_BAG_POLICIES)
        raise ValueError(f"cannot save a SklearnConfidenceClassifier with out_of_bag=True: a file names only the "
                         f"estimator; use one of the policy names {names} (the forests with the out-of-bag "
                         f"confidence)")
    if isinstance(policy, SklearnConfidenceClassifier) and getattr(policy, "balanced", False) is not False:
        raise ValueError("cannot save a SklearnConfidenceClassifier with balanced=True: a file names only the "
                         "estimator; use the policy name 'extra-trees-balanced'")
    est = policy.estimator if isinstance(policy, SklearnConfidenceClassifier) else policy
    name = type(est).__name__
    if policy_classes().get(name) is not type(est):
        raise ValueError(f"cannot save a policy of class {type(est).__module__}.{type(est).__qualname__}: a saved "
                         f"learner or recording may name one of {', '.join(sorted(policy_classes()))} "
                         f"or {', '.join(CLASSIFIER_NAMES)}")
    params = _plain(est.get_params(deep=False))
    if not _is_json(params):
        raise ValueError(f"cannot save a learner whose policy {name} has parameters that are not plain "
                         f"JSON values; use a named policy or simple parameters")
    return {"class": name, "params": params}


def policy_from_json(spec, where="", field="config.policy"):
    """The policy a file names (see the module docstring), checked; never imports or calls by name.

    Raises:
        ValueError: anything else; the message starts with ``where`` and the field.
    """
    prefix = f"{where}: " if where else ""
    try:
        return _policy_from_json(spec, field)
    except _Invalid as e:
        raise ValueError(f"{prefix}{e}") from None


def _policy_from_json(spec, field):
    if isinstance(spec, str):
        if spec not in CLASSIFIER_NAMES:
            raise _Invalid(field, f"unknown policy {spec!r}; expected one of {CLASSIFIER_NAMES}")
        return spec
    if not isinstance(spec, dict) or set(spec) - {"class", "params"} or "class" not in spec:
        raise _Invalid(field, f'a policy is a name or {{"class": NAME, "params": {{...}}}}, got {_short(spec)}')
    cls = _class_of(spec["class"], f"{field}.class")
    params = spec.get("params", {})
    if not isinstance(params, dict):
        raise _Invalid(f"{field}.params", f"must be an object, got {_short(params)}")
    known = set(cls().get_params(deep=False))
    unknown = sorted(set(params) - known)
    if unknown:
        raise _Invalid(f"{field}.params", f"{cls.__name__} has no parameter {', '.join(map(repr, unknown))}")
    if not _is_json(params):
        raise _Invalid(f"{field}.params", "values must be plain, finite JSON values")
    _check_size(params, f"{field}.params")
    if cls in (policy_classes()["GaussianMixtureClassifier"], policy_classes()["CellGaussianMixtureClassifier"]):
        _check_gmm_params(params, f"{field}.params")
        params = dict(params)
        if params.get("start_components") is not None:
            params["start_components"] = {int(k): v for k, v in params["start_components"].items()}
        return cls(**params)
    if isinstance(params.get("class_weight"), dict):  # JSON made the classes (integer actions) strings
        params = dict(params)
        params["class_weight"] = {int(k) if re.fullmatch(r"-?\d+", k) else k: v
                                  for k, v in params["class_weight"].items()}
    est = cls(**params)
    try:
        est._validate_params()  # scikit-learn's own parameter constraints, without fitting
    except (ValueError, TypeError) as e:
        raise _Invalid(f"{field}.params", str(e)) from None
    return est


#: A file may not ask for an absurd model: the largest integer parameter (n_estimators, max_iter,
#: a layer's width, ...), and the largest product of a list of them (an MLP's layer sizes).
MAX_PARAMETER = 100_000
MAX_PRODUCT = 10**7
_SEEDS = ("random_state", "seed")


def _check_size(params, where):
    for name, v in params.items():
        if name in _SEEDS:
            if v is not None and not (_int(v) and 0 <= v < 2**32):
                raise _Invalid(f"{where}.{name}", f"must be an integer in [0, 2**32) or null, got {_short(v)}")
            continue
        values = v if isinstance(v, list) else [v]
        if isinstance(v, list) and len(v) > 100:
            raise _Invalid(f"{where}.{name}", f"a list of at most 100 values, got {len(v)}")
        ints = [abs(x) for x in values if _int(x)]
        product = 1
        for x in ints:
            product *= max(x, 1)
        if any(x > MAX_PARAMETER for x in ints) or product > MAX_PRODUCT:
            raise _Invalid(f"{where}.{name}", f"integers of at most {MAX_PARAMETER}, and a product of at most "
                                              f"{MAX_PRODUCT} for a list (a file may not ask for an absurd model), "
                                              f"got {_short(v)}")


def _check_gmm_params(params, where):
    def integer(name, low):
        v = params.get(name)
        if name in params and not (_int(v) and v >= low):
            raise _Invalid(f"{where}.{name}", f"must be an integer >= {low}, got {_short(v)}")

    integer("max_components", 1)
    integer("min_points_per_component", 1)
    if "random_state" in params and params["random_state"] is not None:
        integer("random_state", 0)
    if "search" in params and not isinstance(params["search"], bool):
        raise _Invalid(f"{where}.search", f"must be true or false, got {_short(params['search'])}")
    if "reg_covar" in params and not (_real(params["reg_covar"]) and params["reg_covar"] > 0):
        raise _Invalid(f"{where}.reg_covar", f"must be a number > 0, got {_short(params['reg_covar'])}")
    if "bic_penalty" in params and not (_real(params["bic_penalty"]) and params["bic_penalty"] > 0):
        raise _Invalid(f"{where}.bic_penalty", f"must be a number > 0, got {_short(params['bic_penalty'])}")
    if "class_prior" in params:
        from .classifiers import CLASS_PRIORS

        if not (isinstance(params["class_prior"], str) and params["class_prior"] in CLASS_PRIORS):
            raise _Invalid(f"{where}.class_prior", f"must be one of {', '.join(CLASS_PRIORS)}, got "
                                                   f"{_short(params['class_prior'])}")
    if params.get("start_components") is not None:
        _components(params["start_components"], f"{where}.start_components")
    if "discrete_features" in params:
        v = params["discrete_features"]
        if not (isinstance(v, list) and v and all(_int(j) and 0 <= j < 10_000 for j in v)):
            raise _Invalid(f"{where}.discrete_features", f"must be a non-empty list of column indices, got {_short(v)}")
    if "cell_prior" in params and not (_real(params["cell_prior"]) and params["cell_prior"] > 0):
        raise _Invalid(f"{where}.cell_prior", f"must be a number > 0, got {_short(params['cell_prior'])}")


def _short(v, limit=60) -> str:
    text = repr(v)
    return text if len(text) <= limit else text[:limit] + "..."


#: Upper bound on a saved component count (the classifier caps it by the data anyway).
_MAX_COMPONENTS = 10_000


def _components(value, where):
    if not isinstance(value, dict):
        raise _Invalid(where, f"must be an object {{action: count}}, got {_short(value)}")
    for k, v in value.items():
        try:
            int(k)
        except (TypeError, ValueError):
            raise _Invalid(where, f"key {k!r} is not an action number") from None
        if not (_int(v) and 1 <= v <= _MAX_COMPONENTS):
            raise _Invalid(f"{where}.{k}", f"must be an integer in [1, {_MAX_COMPONENTS}], got {_short(v)}")
    return {str(k): int(v) for k, v in value.items()}


def check_model_info(model, n_demonstrations, where="model"):
    """A ``{"trained_on": n, "components": ...}`` record checked against ``n_demonstrations``.

    Returns:
        ``(trained_on, components)`` with components as ``{str: int}`` or None.
    """
    if not isinstance(model, dict):
        raise _Invalid(where, f"must be an object, got {_short(model)}")
    n = model.get("trained_on", n_demonstrations)
    if not (_int(n) and 0 <= n <= n_demonstrations):
        raise _Invalid(f"{where}.trained_on", f"must be an integer in [0, {n_demonstrations}] (the number of "
                                              f"demonstrations), got {_short(n)}")
    comps = model.get("components")
    return int(n), (None if comps is None else _components(comps, f"{where}.components"))


def check_demonstrations(items, n_features=None, actions=None, where="demonstrations") -> list:
    """Saved demonstrations (``[{"state", "action", "source", "step"}, ...]``) checked.

    Returns:
        a list of ``(state tuple, action, source, step)``.
    """
    if not isinstance(items, list):
        raise _Invalid(where, f"must be a list, got {_short(items)}")
    out = []
    for i, d in enumerate(items):
        at = f"{where}[{i}]"
        if not isinstance(d, dict):
            raise _Invalid(at, f"must be an object, got {_short(d)}")
        missing = [k for k in ("state", "action", "source", "step") if k not in d]
        if missing:
            raise _Invalid(at, f"missing {', '.join(missing)}")
        s = d["state"]
        if not (isinstance(s, list) and s and all(_real(x) and abs(x) <= MAX_ABS_STATE for x in s)):
            raise _Invalid(f"{at}.state", f"must be a non-empty list of numbers within +-{MAX_ABS_STATE:g}, "
                                          f"got {_short(s)}")
        if n_features is not None and len(s) != n_features:
            raise _Invalid(f"{at}.state", f"has length {len(s)}, expected {n_features}")
        n_features = len(s)
        a = d["action"]
        if not _int(a) or not -2**63 <= a < 2**63 or (actions is not None and a not in actions):  # as the learner takes
            raise _Invalid(f"{at}.action", f"must be a 64-bit integer{'' if actions is None else f' in {actions}'}, "
                                           f"got {_short(a)}")
        if d["source"] not in SOURCES:
            raise _Invalid(f"{at}.source", f"must be one of {SOURCES}, got {_short(d['source'])}")
        if not (_int(d["step"]) and d["step"] >= 0):
            raise _Invalid(f"{at}.step", f"must be an integer >= 0, got {_short(d['step'])}")
        out.append((tuple(float(x) for x in s), int(a), d["source"], int(d["step"])))
    return out


_FORMAT = "cba-learner"
_VERSION = 1


def check_saved_learner(data, where=""):
    """The envelope of a saved learner (`cba.CBALearner.to_dict` output) checked: format, version,
    config (an object), timestep, demonstrations and model. Returns ``data`` unchanged.

    Raises:
        ValueError: naming ``where`` and the field that is wrong.
    """
    prefix = f"{where}: " if where else ""
    try:
        if not isinstance(data, dict) or data.get("format") != _FORMAT:
            raise _Invalid("", f"not a saved cba learner (missing format {_FORMAT!r})")
        v = data.get("version")
        if not _int(v) or v != _VERSION:
            raise _Invalid("version", f"saved learner has version {_short(v)}; this cba reads version {_VERSION}")
        if not isinstance(data.get("config"), dict):
            raise _Invalid("config", f"must be an object, got {_short(data.get('config'))}")
        n_features = data["config"].get("n_features")
        demos = check_demonstrations(data.get("demonstrations", []),
                                     n_features if _int(n_features) and n_features >= 1 else None)
        t = data.get("timestep", max((d[3] for d in demos), default=0))
        if not (_int(t) and t >= 0):
            raise _Invalid("timestep", f"must be an integer >= 0, got {_short(t)}")
        if data.get("model") is not None:
            check_model_info(data["model"], len(demos))
        if "versions" in data and not isinstance(data["versions"], dict):
            raise _Invalid("versions", f"must be an object, got {_short(data['versions'])}")
    except _Invalid as e:
        raise ValueError(f"{prefix}{e}") from None
    return data


def read_json_file(path, what="file", limit=MAX_FILE_BYTES):
    """Parse a JSON file of at most ``limit`` bytes; every failure is a ValueError naming it.

    Raises:
        FileNotFoundError: no such file.
        ValueError: too large, not UTF-8, not JSON (with the line), or nested too deeply.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path}: is a folder, not a {what}")
    with open(path, "rb") as f:
        raw = f.read(limit + 1)
    if len(raw) > limit:
        raise ValueError(f"{path}: larger than {limit // 2**20} MiB, not a {what}")
    try:
        return json.loads(raw.decode("utf-8"), parse_constant=reject_constant)
    except UnicodeDecodeError as e:
        raise ValueError(f"{path}: not a {what} (not UTF-8 text: {e.reason} at byte {e.start})") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}:{e.lineno}: not a {what} ({e.msg})") from None
    except ValueError as e:  # a NaN or Infinity literal
        raise ValueError(f"{path}: not a {what} ({e})") from None
    except RecursionError:
        raise ValueError(f"{path}: not a {what} (JSON nested too deeply)") from None


def reject_constant(name):
    """``json.loads(..., parse_constant=)``: the writers never write NaN or Infinity (they write
    the strings "nan", "inf"), so a literal one is not a file of ours."""
    raise ValueError(f"a non-finite number {name} (this project writes them as strings)")


def software_versions() -> dict:
    """The versions a recording or a saved learner is stamped with: cba-teach, numpy, scikit-learn, Python.

    Example:
        >>> sorted(software_versions())
        ['cba-teach', 'numpy', 'python', 'scikit-learn']
    """
    from importlib import metadata

    import numpy
    import sklearn

    try:
        ours = metadata.version("cba-teach")
    except metadata.PackageNotFoundError:  # run from a source tree that was never installed
        ours = "unknown"
    return {"cba-teach": ours, "numpy": numpy.__version__, "scikit-learn": sklearn.__version__,
            "python": platform.python_version()}


def version_differences(recorded) -> list[str]:
    """What differs between ``recorded`` versions (a file's ``versions``) and this machine's.

    Example:
        >>> version_differences({"numpy": "0.1"})[0].startswith("numpy 0.1 (here ")
        True
    """
    if not isinstance(recorded, dict):
        return []
    here = software_versions()
    return [f"{name} {recorded[name]} (here {here[name]})" for name in here
            if name in recorded and str(recorded[name]) != here[name]]
