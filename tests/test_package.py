"""Packaging: one version, read by hatchling from ``ttdesign/__init__.py``."""

import importlib.metadata
import importlib.resources
import re

import ttdesign


def test_version_is_single_sourced():
    assert ttdesign.__version__ == importlib.metadata.version("ttdesign")
    assert re.fullmatch(r"\d+\.\d+\.\d+(\S*)", ttdesign.__version__)


def test_the_package_says_it_is_typed():
    """PEP 561: the ``py.typed`` marker ships in the package (the wheel takes the whole
    ``src/ttdesign`` folder), so a type checker reads ttdesign's annotations."""
    assert (importlib.resources.files("ttdesign") / "py.typed").is_file()
