"""The package's folders are its layers, and imports only go down (read from the source, not run).

    files, stats, data,   foundation: no package imports, no jax
    renamed
    physics               < envs < learn, baselines (siblings) < run < analysis
    __init__, __main__    the facade and the command line, above everything

``analysis`` reads results files only, so it never imports jax (or flax, optax), nor subprocess (it
starts no job).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "jaxrl_delay"
RANK = {"files": 0, "stats": 0, "data": 0, "renamed": 0, "physics": 1, "envs": 2, "learn": 3, "baselines": 3, "run": 4, "analysis": 5}
JAX = {"jax", "jaxlib", "flax", "optax"}


def layer_of(module: str) -> str | None:
    """``jaxrl_delay.envs.structural`` -> ``envs``; the facade/CLI -> None."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in RANK else None


def imports(path: Path) -> set[str]:
    """Absolute names of everything ``path`` imports (relative imports resolved)."""
    module = "jaxrl_delay." + ".".join(path.relative_to(PACKAGE).with_suffix("").parts)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    return imports_in(path.read_text(), package.removesuffix(".__init__"))


def imports_in(source: str, package: str) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            out.add(name)
            out |= {f"{name}.{alias.name}" for alias in node.names}  # "from . import report"
    return out


SOURCES = sorted(PACKAGE.rglob("*.py"))


def test_every_module_sits_in_a_layer():
    for path in SOURCES:
        rel = path.relative_to(PACKAGE)
        assert rel.parts[0] in RANK or rel.with_suffix("").parts[0] in RANK or rel.name in ("__init__.py", "__main__.py"), rel


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_only_go_down(path):
    module = "jaxrl_delay." + ".".join(path.relative_to(PACKAGE).with_suffix("").parts)
    assert upward_imports(module, imports(path)) == []


def upward_imports(module: str, names) -> list[str]:
    own = layer_of(module)
    if own is None:
        return []  # the facade and the command line may import any layer
    return [f"{module} (layer {own}) imports {name}" for name in sorted(names)
            if name.startswith("jaxrl_delay.") and layer_of(name) not in (None, own)
            and RANK[layer_of(name)] >= RANK[own]]


@pytest.mark.parametrize("path", [p for p in SOURCES if layer_of("jaxrl_delay." + ".".join(
    p.relative_to(PACKAGE).with_suffix("").parts)) in ("analysis", "files", "stats", "data", "renamed")],
    ids=lambda p: p.name)
def test_analysis_and_the_foundation_never_import_jax(path):
    roots = {name.split(".")[0] for name in imports(path)}
    assert not roots & JAX, f"{path.name} imports {sorted(roots & JAX)}"


@pytest.mark.parametrize("path", [p for p in SOURCES if layer_of("jaxrl_delay." + ".".join(
    p.relative_to(PACKAGE).with_suffix("").parts)) == "analysis"], ids=lambda p: p.name)
def test_analysis_never_starts_a_job(path):
    """The analysis layer reads finished run folders and renders reports; the jobs are Hydra configs
    (sweeps/), run by ``python -m jaxrl_delay -m``, never by a subprocess of the analysis."""
    roots = {name.split(".")[0] for name in imports(path)}
    assert "subprocess" not in roots, f"{path.name} imports subprocess"


def test_the_checker_sees_a_violation():
    """The rule above is not vacuous: upward and sideways imports, relative or absolute, are caught."""
    source = "from ..learn import dqn\nfrom ..baselines.lqr import make_lqr\nimport jaxrl_delay.run.config\n"
    names = imports_in(source, "jaxrl_delay.envs")
    assert {line.split()[-1].split(".")[1] for line in upward_imports("jaxrl_delay.envs.probe", names)} == {
        "learn", "baselines", "run"}
    assert upward_imports("jaxrl_delay.learn.probe", imports_in("from ..baselines import lqr", "jaxrl_delay.learn"))
    assert upward_imports("jaxrl_delay.run.probe", imports_in("from ..learn import dqn", "jaxrl_delay.run")) == []


def test_no_function_runs_past_80_lines():
    long = []
    for path in SOURCES:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno + 1 > 80:
                long.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {node.name} ({node.end_lineno - node.lineno + 1})")
    assert not long, long
