"""Shared test set-up: headless pygame (``dummy`` renders black frames in highway-env)."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
