"""Where and from what code a stored result was made (chapter 3 onwards: every stored
table's provenance line): the git commit and the machine, recorded by
:func:`dbc_book.results.run`."""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
from pathlib import Path

import torch

import dbc_book
import dbc_lite
from dbc_lite import device

RESULTS_ENV = "DBC_LITE_RESULTS"  # the results folder, when not the repository's results/
REPO_ROOT = Path(dbc_book.__file__).resolve().parent.parent
# The code a result depends on: the method library and the machinery that runs it.
PACKAGES = (dbc_lite, dbc_book)


def git_commit() -> str | None:
    """HEAD's commit, with ``+dirty`` when the library differs from it; ``None`` outside a
    git checkout."""
    try:
        def git(*args):
            return subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True,
                                  text=True, check=True).stdout.strip()
        dirty = git("status", "--porcelain", "--", "dbc_lite", "dbc_book")
        return git("rev-parse", "HEAD") + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return None


def code_hash() -> str:
    """First 16 hex digits of the sha256 of the code's source (every ``.py`` file of
    :data:`PACKAGES`, with its path): the same code gives the same hash, whatever is
    committed beside it (results, notes)."""
    h = hashlib.sha256()
    for package in PACKAGES:
        folder = Path(package.__file__).resolve().parent
        for path in sorted(folder.rglob("*.py")):
            name = f"{folder.name}/{path.relative_to(folder)}"
            h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def machine(on: torch.device | None = None) -> dict:
    """The platform, CPU, torch threads and version, GPU (if any) of this process, and
    the device the run trained on (``on``, default :func:`dbc_lite.device.current`); the
    device is provenance, not configuration: a run on the CPU hashes as it always did."""
    return {"platform": platform.platform(), "processor": platform.processor() or
            platform.machine(), "cpu_count": os.cpu_count(),
            "torch_threads": torch.get_num_threads(), "torch": torch.__version__,
            "gpu": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
            "device": device.describe(on or device.current()), "name": machine_name()}


def _cpuinfo(field: str) -> str:
    """A field of the first CPU in /proc/cpuinfo (``model name``, ``vendor_id``); where
    there is none, what :mod:`platform` says of the processor."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith(field):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_name() -> str:
    """The device in words: the CPU model, the torch threads and the GPU, for the
    provenance of timings."""
    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else "no GPU"
    threads = torch.get_num_threads()
    return (f"{_cpuinfo('model name')}, {threads} torch thread{'s' * (threads != 1)}, "
            f"{gpu}")


def machine_words(machine: dict | str | None) -> str:
    """A stored record's machine as a page shows it: its name (:func:`machine_name`) where
    the record has one, else "machine not recorded" with its processor. Names stored
    before the singular was mended read "1 torch threads"; they are shown mended."""
    if isinstance(machine, dict):
        processor = machine.get("processor")
        machine = machine.get("name") or (
            f"machine not recorded ({processor})" if processor else None)
    if not machine:
        return "machine not recorded"
    return machine.replace(" 1 torch threads", " 1 torch thread")


def cpu_kind() -> str:
    """The CPU's vendor and the vector instructions torch uses on it (``AuthenticAMD-AVX2``,
    ``GenuineIntel-AVX512``): float rounding, and so a smoke run's last digits, can differ
    between kinds, not within one."""
    return f"{_cpuinfo('vendor_id')}-{torch.backends.cpu.get_cpu_capability()}".replace(" ", "_")
