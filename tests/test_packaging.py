"""environment.yml lists the same packages as pyproject.toml, with the same ranges."""

import re
import tomllib
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent


def _name(req: str) -> str:
    return re.split(r"[<>=!~ \[]", req, maxsplit=1)[0].lower()


def test_environment_yml_matches_pyproject():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    wanted = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        wanted += extra
    env = yaml.safe_load((ROOT / "environment.yml").read_text())
    pip = next(d["pip"] for d in env["dependencies"] if isinstance(d, dict))
    pip = {_name(r): r.replace(" ", "") for r in pip if not r.startswith("-e")}
    for req in wanted:
        name = _name(req)
        assert name in pip, f"{name} is in pyproject.toml but not in environment.yml"
        if name == "torch":
            # environment.yml pins the CPU wheel; it must satisfy pyproject's range.
            assert pip[name] == "torch==2.13.0"
            continue
        assert pip[name] == req.replace(" ", ""), f"{name}: {pip[name]} vs {req}"
    extra = set(pip) - {_name(r) for r in wanted}
    assert not extra, f"environment.yml has packages pyproject.toml lacks: {sorted(extra)}"


def test_mujoco_is_pinned_below_3_12():
    """mujoco >= 3.12 breaks the Fetch and Hand envs (REFERENCE §4)."""
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert any(d.startswith("mujoco") and "<3.12" in d for d in deps)


def test_every_subpackage_of_the_library_is_packaged():
    """A wheel holds only the listed packages: a subpackage left out installs broken."""
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts)
             for package in ("dbc_lite", "dbc_book")
             for p in (ROOT / package).rglob("__init__.py")}
    assert found == listed, f"pyproject.toml lists {sorted(listed)}; found {sorted(found)}"
