"""The tree shows the architecture (docs/architecture.md): the parts, who may import whom, and a
repository that stands alone."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from tests.conftest import ROOT

PACKAGE = ROOT / "plc_runtime"
VOCABULARY = {"image", "journal", "geometry"}
TOP_LEVEL = {"__init__.py", "image.py", "journal.py", "geometry.py", "wiring.py", "py.typed"}

# docs/architecture.md's table: the parts each part may import, besides the shared vocabulary
BELOW_SIM = {"config", "io", "logic", "rtde", "robot", "scan", "faults", "wiring"}
ALLOWED: dict[str, set[str]] = {
    "config": set(),
    "io": {"config"},
    "logic": {"config"},
    "rtde": {"config"},
    "robot": {"config", "logic", "rtde"},
    "scan": {"config", "io", "logic", "rtde"},
    "faults": {"config", "rtde", "scan"},
    "wiring": {"config", "faults", "io", "logic", "rtde", "robot", "scan"},
    "sim": BELOW_SIM,
    "study": BELOW_SIM | {"sim"},
    "ops": {"config", "rtde", "scan"},  # the plant interfaces and the recorder: published images, stats, RTDE
    "bridge": BELOW_SIM,
    "image": set(),
    "journal": set(),
    "geometry": set(),
}


def _part(path: Path) -> str:
    relative = path.relative_to(PACKAGE).parts
    return relative[0].removesuffix(".py")


def _imported_parts(path: Path) -> set[str]:
    """The plc_runtime parts a module imports (``from plc_runtime import x`` counts as part ``x``)."""
    parts: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names: list[str] = []
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "plc_runtime":
            if node.module == "plc_runtime":
                names = [f"plc_runtime.{a.name}" for a in node.names]
            else:
                names = [node.module]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names if a.name.split(".")[0] == "plc_runtime"]
        parts.update(name.split(".")[1] for name in names if "." in name)
    return parts


MODULES = sorted(PACKAGE.rglob("*.py"))


def test_the_top_level_holds_only_the_shared_vocabulary_and_the_wiring() -> None:
    files = {p.name for p in PACKAGE.iterdir() if p.is_file()}
    assert files <= TOP_LEVEL, f"unexpected modules at the top: {sorted(files - TOP_LEVEL)}"
    folders = {p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name != "__pycache__"}
    assert {"app", "config", "scan", "io", "logic", "rtde", "robot", "faults", "sim", "study"} <= folders


@pytest.mark.parametrize("module", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_flow_downward_only(module: Path) -> None:
    part = _part(module)
    if part in ("app", "__init__"):
        return
    imported = _imported_parts(module) - VOCABULARY - {part}
    allowed = ALLOWED.get(part)
    assert allowed is not None, f"{part}: a part docs/architecture.md does not list"
    assert imported <= allowed, f"{module.relative_to(ROOT)} imports {sorted(imported - allowed)}"


def test_nothing_outside_app_imports_app_and_the_daemon_imports_neither_sim_nor_study() -> None:
    outside = [m for m in MODULES if _part(m) != "app" and "app" in _imported_parts(m)]
    assert outside == []
    daemon = _imported_parts(PACKAGE / "app" / "daemon.py")
    assert not daemon & {"sim", "study"}


def test_ops_reads_what_the_scan_publishes_never_its_working_state() -> None:
    """ops/ takes the scan's statistics from scan/ and nothing else of it (no executor, program); the
    recorder also takes the observer base it hands its copies off through (docs/recording.md)."""
    for module in (PACKAGE / "ops").rglob("*.py"):
        allowed = {"plc_runtime.scan.stats"}
        if module.name.startswith("recording"):
            allowed.add("plc_runtime.scan.cycle")
        for node in ast.walk(ast.parse(module.read_text(encoding="utf-8"))):
            name = node.module if isinstance(node, ast.ImportFrom) else None
            if name and name.startswith("plc_runtime.scan"):
                assert name in allowed, f"{module}: imports {name}"


def test_logic_imports_only_numpy_the_image_and_config_types() -> None:
    for module in (PACKAGE / "logic").rglob("*.py"):
        for node in ast.walk(ast.parse(module.read_text(encoding="utf-8"))):
            names = [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            names += [a.name for a in node.names] if isinstance(node, ast.Import) else []
            for name in names:
                top = name.split(".")[0]
                allowed = {"numpy", "plc_runtime", "__future__", "dataclasses", "enum", "math", "typing",
                           "collections", "functools", "itertools", "bisect"}
                if module.name == "kernels.py":
                    allowed.add("numba")  # the compiled twins of the numpy paths (the jit extra)
                assert top in allowed, f"{module}: imports {name}"
                if top == "plc_runtime":
                    assert name.split(".")[1] in {"image", "config", "logic", "geometry"}, f"{module}: {name}"


def test_the_daemon_and_simulate_build_their_scan_through_build_scan() -> None:
    for path in ("app/daemon.py", "sim/runner.py"):
        text = (PACKAGE / path).read_text(encoding="utf-8")
        assert "build_scan(" in text, path
        assert "CellCycle(" not in text and "ScanExecutor(" not in text, f"{path} composes a scan by hand"


# The repository stands alone: no pointer to documents a user of it does not have.
OUTSIDE_DOCUMENTS = re.compile(r"DESIGN|pitfall|reference/|shared/")
OUTSIDE_IN_TESTS = re.compile(r"DESIGN|pitfall")


def _texts(*globs: str) -> list[Path]:
    return sorted(p for g in globs for p in ROOT.glob(g) if p.is_file() and "__pycache__" not in p.parts)


@pytest.mark.parametrize(
    "path",
    _texts("plc_runtime/**/*.py", "plc_runtime/**/*.csv", "docs/**/*.md", "README.md"),
    ids=lambda p: str(p.relative_to(ROOT)),
)
def test_code_and_docs_name_no_document_outside_the_repository(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    found = [(n, line) for n, line in enumerate(text.splitlines(), 1) if OUTSIDE_DOCUMENTS.search(line)]
    assert found == [], f"{path.relative_to(ROOT)}: {found[:3]}"


@pytest.mark.parametrize("path", _texts("tests/**/*.py"), ids=lambda p: str(p.relative_to(ROOT)))
def test_tests_name_no_design_document(path: Path) -> None:
    if path.name == "test_layout.py":
        return  # this file holds the patterns themselves
    text = path.read_text(encoding="utf-8")
    found = [(n, line) for n, line in enumerate(text.splitlines(), 1) if OUTSIDE_IN_TESTS.search(line)]
    assert found == [], f"{path.relative_to(ROOT)}: {found[:3]}"
