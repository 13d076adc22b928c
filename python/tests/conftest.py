"""Shared fixtures: the command-line programs (``tuner``, ``host-sim``) the Python
package is checked against, bit for bit.

``OCD_BIN`` names the folder that holds them (CI: ``target/release``); without it the
usual cargo target folders are tried. A test that needs a program that is not there
fails (it is not skipped): build them with ``cargo build --release -p tuner -p host-sim -p cartpole``.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any, Dict, List

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _bin_dirs() -> List[Path]:
    dirs = []
    if os.environ.get("OCD_BIN"):
        dirs.append(Path(os.environ["OCD_BIN"]))
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    dirs += [target / "release", target / "debug", ROOT / "target" / "release", ROOT / "target" / "debug"]
    return dirs


def program(name: str) -> Path:
    """The path of the workspace program ``name``; fails the test if it is not built."""
    for d in _bin_dirs():
        p = d / name
        if p.is_file() and os.access(p, os.X_OK):
            return p
    pytest.fail(
        f"no {name} program in {', '.join(map(str, _bin_dirs()))}: "
        "build it with `cargo build --release -p tuner -p host-sim -p cartpole` or set OCD_BIN"
    )


@pytest.fixture(scope="session")
def tuner() -> Path:
    """The ``tuner`` program."""
    return program("tuner")


@pytest.fixture(scope="session")
def host_sim() -> Path:
    """The ``host-sim`` program."""
    return program("host-sim")


@pytest.fixture(scope="session")
def cartpole_tuner() -> Path:
    """The cart-pole's ``tuner`` (``cartpole-tuner``, examples/cartpole)."""
    return program("cartpole-tuner")


@pytest.fixture(scope="session")
def cartpole_sim() -> Path:
    """The cart-pole's ``host-sim`` (``cartpole-sim``, examples/cartpole)."""
    return program("cartpole-sim")


def run(cmd: List[Any], **kw: Any) -> subprocess.CompletedProcess:
    """Runs a command, capturing its output as text."""
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)


def cli_search(tuner: Path, out: Path, *args: Any) -> Dict[str, Any]:
    """``tuner search --out OUT ARGS -q``; its result file as a dict."""
    r = run([tuner, "search", "--out", out, "-q", *args])
    assert r.returncode == 0, r.stderr
    return json.loads(out.read_text())


def without_provenance(r: Dict[str, Any]) -> Dict[str, Any]:
    """A result without its provenance (the build that wrote it)."""
    r = dict(r)
    r.pop("provenance")
    return r
