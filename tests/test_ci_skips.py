"""Under CI a skipped test fails the run, saying what to install (tests/conftest.py);
elsewhere it is skipped. Checked by running pytest on small test files beside a copy of
the suite's conftest."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

NEEDS_THINGS = '''
import pytest

def test_needs_a_browser():
    pytest.skip("chromium and chromedriver are not installed (make browser-deps installs them)")

def test_needs_the_datasets(official_dir):
    pass
'''
NEEDS_A_PACKAGE = '''
import pytest

selenium = pytest.importorskip("selenium_is_not_installed_here")

def test_uses_it():
    pass
'''


def _pytest(folder: Path, files: list[str], ci: str | None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    env["DBC_LITE_DATA_DIR"] = str(folder / "empty")  # a folder without the datasets
    if ci is not None:
        env["CI"] = ci
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q",
                           "-rfEs", *files], cwd=folder, env=env, capture_output=True,
                          text=True, timeout=300)


@pytest.mark.slow
def test_skips_fail_under_ci_with_what_to_install(tmp_path):
    shutil.copy(Path(__file__).with_name("conftest.py"), tmp_path / "conftest.py")
    (tmp_path / "empty").mkdir()
    (tmp_path / "test_needs_things.py").write_text(NEEDS_THINGS)
    (tmp_path / "test_needs_a_package.py").write_text(NEEDS_A_PACKAGE)

    both = ["test_needs_things.py", "test_needs_a_package.py"]
    run = _pytest(tmp_path, [*both, "--continue-on-collection-errors"], ci="true")
    assert run.returncode == 1, run.stdout
    assert run.stdout.count("CI is set, so this skip fails the run") >= 3, run.stdout
    assert "sudo apt-get install chromium chromium-driver" in run.stdout
    assert "empty holds no maze.pt (from DBC_LITE_DATA_DIR)" in run.stdout
    assert "data.official_path" in run.stdout  # how to get the datasets
    assert "selenium_is_not_installed_here" in run.stdout

    # Outside CI the same tests are skipped and the run passes.
    run = _pytest(tmp_path, both, ci=None)
    assert run.returncode == 0, run.stdout
    assert "3 skipped" in run.stdout
