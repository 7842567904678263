"""The package's architecture is enforced, not only described: the import contracts of
``pyproject.toml`` hold (and do catch a violation), ruff is clean, and the public API is
importable from the top level."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _lint_imports(cwd: Path) -> subprocess.CompletedProcess:
    exe = shutil.which("lint-imports")
    if exe is None:  # pragma: no cover - the [test] extra installs import-linter
        pytest.fail("lint-imports not found; install the test extra: pip install -e '.[test]'")
    return subprocess.run([exe, "--no-cache"], cwd=cwd, capture_output=True, text=True, env=_env(cwd))


def _env(path: Path) -> dict:
    import os

    return {**os.environ, "PYTHONPATH": str(path)}


def test_import_contracts_hold():
    result = _lint_imports(ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "broken" in result.stdout and " 0 broken" in result.stdout


def test_contract_fails_when_core_imports_the_renderer(tmp_path):
    """Prove the layer contract bites: a copy of the package whose core imports the
    renderer is refused."""
    shutil.copytree(ROOT / "eri3d", tmp_path / "eri3d", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    ratio = tmp_path / "eri3d" / "core" / "ratio.py"
    ratio.write_text(ratio.read_text() + "\nfrom ..render import renderer as _renderer  # noqa\n")
    result = _lint_imports(tmp_path)
    assert result.returncode != 0
    assert "eri3d.core.ratio -> eri3d.render" in result.stdout


@pytest.mark.parametrize("args", [["check", "."], ["format", "--check", "."]])
def test_ruff_is_clean(args):
    exe = shutil.which("ruff")
    if exe is None:  # pragma: no cover
        pytest.fail("ruff not found; install the test extra: pip install -e '.[test]'")
    result = subprocess.run([exe, *args], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_public_api_and_module_entry_point():
    import eri3d

    for name in ("expression_ratio", "apply_ratio", "map_expression", "load_face_model", "Renderer", "Scene"):
        assert hasattr(eri3d, name), name
    out = subprocess.run([sys.executable, "-m", "eri3d", "--version"], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0 and out.stdout.strip() == f"eri3d {eri3d.__version__}"


def test_importing_eri3d_does_not_start_opengl():
    code = "import sys, eri3d; print('pyrender' in sys.modules, 'OpenGL' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.stdout.split() == ["False", "False"], out.stdout + out.stderr


def test_every_module_imports_first():
    """Each module of the package can be the first one imported (no import cycle that only
    an import order hides: ``scripts/readme/photo_example.py`` importing ``eri3d.app.from_photo``
    first died with a circular ImportError). One fresh interpreter, the eri3d modules
    dropped from ``sys.modules`` before each import. The Blender add-on needs Blender's
    ``bpy`` and only it may miss it."""
    code = """
import importlib, pkgutil, sys
import eri3d
names = sorted(m.name for m in pkgutil.walk_packages(eri3d.__path__, "eri3d.") if not m.name.endswith("__main__"))
failed = []
for name in names:
    for key in [k for k in sys.modules if k == "eri3d" or k.startswith("eri3d.")]:
        del sys.modules[key]
    try:
        importlib.import_module(name)
    except ImportError as exc:
        if name == "eri3d.app.blender_addon" and exc.name == "bpy":
            continue  # the add-on runs inside Blender, which provides bpy (tests/test_blender.py imports it there)
        failed.append(f"{name}: {exc}")
print(len(names), "modules")
print("\\n".join(failed))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert out.returncode == 0, out.stderr
    first, *failed = out.stdout.strip().splitlines()
    assert int(first.split()[0]) > 50 and not failed, "\n".join(failed)


def test_commands_are_leaves_and_the_cli_lists_them():
    """No module of eri3d.app imports the CLI (eri3d.app.cli) but the entry points; importing
    a command module registers nothing (it needs no CLI to exist), and eri3d --help lists
    exactly cli.COMMANDS and the blender group, in that order."""
    import ast

    app_dir = ROOT / "eri3d" / "app"
    importers = []
    for path in sorted(app_dir.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                names = [a.name for a in node.names]
                if node.module == "cli" or (node.module is None and "cli" in names) or node.module == "eri3d.app.cli":
                    importers.append(path.name)
    assert importers == [], importers
    code = "import sys, eri3d.app.map3d, eri3d.app.animate_cmd; print('eri3d.app.cli' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.stdout.strip() == "False", out.stdout + out.stderr

    from eri3d.app import cli

    group = typer_group(cli.app)
    assert list(group.commands) == [name for name, _ in cli.COMMANDS] + ["blender"]
    assert list(group.commands["blender"].commands) == [name for name, _ in cli.BLENDER_COMMANDS]


def typer_group(app):
    import typer.main

    return typer.main.get_command(app)


def test_every_subpackage_ships_in_the_wheel():
    """pyproject's explicit package list names every folder of eri3d with an __init__.py
    (eri3d.validate.checks was missing: the wheel's demo died on its import)."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "eri3d").rglob("__init__.py")}
    assert found - listed == set()
