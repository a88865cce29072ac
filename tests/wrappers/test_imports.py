"""`import wrappers` is light: a CartPole user does not load the highway's simulator or plotting."""

import subprocess
import sys

HEAVY = ("highway_env", "pygame", "pandas", "matplotlib", "sklearn")


def loaded_after(code):
    out = subprocess.run([sys.executable, "-c", f"{code}\nimport sys\nprint(' '.join(sorted(sys.modules)))"],
                         capture_output=True, text=True, timeout=120, check=True).stdout.split()
    return {m for m in HEAVY if m in out}


def test_import_wrappers_loads_none_of_the_heavy_packages():
    assert loaded_after("import wrappers") == set()
    assert loaded_after("import cba") == set()


def test_the_highway_is_still_made_by_id_after_import_wrappers():
    code = "import gymnasium as gym, wrappers\nenv = gym.make(wrappers.ENV_ID)\nprint(type(env.unwrapped).__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "PaperHighwayEnv"


def test_one_env_id():
    import wrappers
    import wrappers.highway

    assert wrappers.highway.ENV_ID is wrappers.ENV_ID == "cba/PaperHighway-v0"
