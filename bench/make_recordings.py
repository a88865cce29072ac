"""Make the sample recordings ``recordings/sample-<mode>.jsonl``, one per method.

Each is a real `cbatui.app.TeachApp` session driven headlessly through Textual's Pilot: a
simulated person (`cbatui.scripted.ScriptedKeys` following ``wrappers.highway.ScriptedDriver``)
presses ← ↑ → as the app shows the road, and the frames are ticked by hand (so the script does
not wait 1/fps per frame). Retrains run in the app's worker thread as in a live session, and
each finishes before the next frame (ticked by hand, frames would otherwise outrun it); the
recording pins down which model each decision used, so the replay is exact however the retrains
fell. The header's ``made_by`` says all this, and ``code`` names the commit. A replay compares
decisions exactly, so a change to cba's numerics (even in the last digit) means running this
script again.

Usage::

    /work/venv/bin/python bench/make_recordings.py                 # all five, 300 frames each
    /work/venv/bin/python bench/make_recordings.py --modes cd --frames 200 --out /tmp/rec
"""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

MODES = ("tg", "ce_s", "ce_m", "cd", "cba")


async def make_one(mode: str, path: Path, *, frames: int, init_demos: int, seed: int) -> dict:
    from cbatui.app import TeachApp
    from cbatui.scripted import ScriptedKeys, drive
    from cbatui.session import make_session
    from wrappers.highway import ScriptedDriver

    made_by = (f"bench/make_recordings.py: cbatui TeachApp driven headlessly through Textual's Pilot by "
               f"cbatui.scripted.ScriptedKeys(wrappers.highway.ScriptedDriver(seed={seed}), method={mode!r}) "
               f"pressing arrow keys; {frames} frames ticked by hand; init_demos={init_demos}; "
               f"retrains in the app's worker thread, each finished before the next frame")
    if path.exists():
        path.unlink()
    wrapper = make_session(mode=mode, seed=seed, init_demos=init_demos, record=path, made_by=made_by,
                           header={"code": _code_version()})
    app = TeachApp(wrapper, seed=seed, ticking=False)
    keys = ScriptedKeys(ScriptedDriver(seed=seed), method=mode)
    async with app.run_test(size=(80, 24)) as pilot:
        await drive(app, pilot, keys, frames, wait_retrains=True)
        await app.workers.wait_for_complete()
        counts = wrapper.learner.demonstration_counts()
        await pilot.press("q")
    return {"mode": mode, "frames": frames, "counts": counts, "keys": keys.pressed, "bytes": path.stat().st_size}


def _code_version() -> str:
    """The git commit the recordings were made with (``+dirty`` when cba/, wrappers/, cbatui/ or bench/
    had local changes: the app and the scripted person make the samples too)."""
    import subprocess

    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "cba", "wrappers", "cbatui", "bench"], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    p.add_argument("--frames", type=int, default=300)
    p.add_argument("--init-demos", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=ROOT / "recordings")
    args = p.parse_args(argv)
    from wrappers.replay import check_recording

    for mode in args.modes:
        path = args.out / f"sample-{mode}.jsonl"
        r = asyncio.run(make_one(mode, path, frames=args.frames, init_demos=args.init_demos, seed=args.seed))
        check = check_recording(path)
        print(f"{path}: {r['frames']} frames, {r['bytes'] / 1024:.0f} KiB, keys pressed {r['keys']}, "
              f"demonstrations {r['counts']}; check: {check.frames_checked} frames, {check.mismatches} mismatches")
    return 0


if __name__ == "__main__":
    sys.exit(main())
