"""The checks of the ament linter tests, run by ``make test`` without the ament linters.

The ``rcdpr_*/test/test_{flake8,pep257,copyright,xmllint}.py`` of the ament templates were never
collected here (and would skip: the ``ament_*`` linters are not in requirements.txt). Style
(flake8, pep257) is ``make lint`` (ruff over the ROS packages too, config in pyproject.toml);
this file checks what remains: the license header of every module of the ROS packages
(ament_copyright; ``setup.py`` and the package ``__init__.py`` files are exempt, as packaging
boilerplate) and that every ``package.xml`` is a well-formed format-3 manifest (ament_xmllint).
"""

from __future__ import annotations

import pathlib
import xml.etree.ElementTree as ET

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("rcdpr_msgs", "rcdpr_ros", "rcdpr_feasibility", "rcdpr_planner")
HEADER = ("# Copyright ", 'Licensed under the Apache License, Version 2.0 (the "License");')


def _modules():
    for pkg in PACKAGES[1:]:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            if f.name not in ("setup.py", "__init__.py"):
                yield f


def header_problems(text: str) -> list[str]:
    """What the copyright/license header at the top of a Python source lacks."""
    head = text.splitlines()[:15]
    out = []
    if not head or not head[0].startswith(HEADER[0]):
        out.append("first line is not '# Copyright <year> <holder>'")
    if not any(HEADER[1] in line for line in head):
        out.append("no Apache-2.0 license notice in the first 15 lines")
    return out


@pytest.mark.parametrize("file", list(_modules()), ids=lambda f: str(f.relative_to(ROOT)))
def test_ros_modules_carry_the_license_header(file):
    assert header_problems(file.read_text(encoding="utf-8")) == []


def manifest_problems(text: str) -> list[str]:
    """What keeps a package.xml from being a format-3 manifest with the required elements."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        return [f"not well-formed XML: {exc}"]
    out = []
    if root.tag != "package" or root.get("format") != "3":
        out.append("root element is not <package format=\"3\">")
    for tag in ("name", "version", "description", "maintainer", "license"):
        if root.find(tag) is None or not (root.find(tag).text or "").strip():
            out.append(f"<{tag}> missing or empty")
    if root.find("export/build_type") is None:
        out.append("<export><build_type> missing")
    if "package_format3.xsd" not in text:
        out.append("no package_format3.xsd schema reference")
    return out


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_manifests_are_format_3(pkg):
    text = (ROOT / pkg / "package.xml").read_text(encoding="utf-8")
    assert manifest_problems(text) == []
    assert ET.fromstring(text).find("name").text == pkg


def test_the_checks_can_fail():
    assert header_problems('"""no header"""\n') == [
        "first line is not '# Copyright <year> <holder>'",
        "no Apache-2.0 license notice in the first 15 lines"]
    assert manifest_problems("<package format='2'><name>x</name></package")[0].startswith("not well-formed")
    assert set(manifest_problems("<package format='2'><name>x</name></package>")) >= {
        "root element is not <package format=\"3\">", "<version> missing or empty",
        "<export><build_type> missing"}
