"""Packaging: one version, read by hatchling from ``ttdesign/__init__.py``."""

import importlib.metadata
import re

import ttdesign


def test_version_is_single_sourced():
    assert ttdesign.__version__ == importlib.metadata.version("ttdesign")
    assert re.fullmatch(r"\d+\.\d+\.\d+(\S*)", ttdesign.__version__)
