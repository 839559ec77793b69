"""requirements.lock (what `make setup` installs) satisfies pyproject.toml's ranges and pins everything."""

import re
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

tomllib = pytest.importorskip("tomllib")  # Python >= 3.11, as the lock's

ROOT = Path(__file__).resolve().parents[1]


def locked() -> dict[str, str]:
    """name -> exact version of every package the lock pins, each with its hashes."""
    text = (ROOT / "requirements.lock").read_text()
    pins = re.findall(r"^([A-Za-z0-9._-]+)==([^\s\\]+) \\\n\s+--hash=sha256:[0-9a-f]{64}", text, re.MULTILINE)
    return {canonicalize_name(n): v for n, v in pins}


def test_the_lock_pins_every_requirement_of_pyproject_within_its_range():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    wanted = [*project["dependencies"], *(r for extra in project["optional-dependencies"].values() for r in extra)]
    pins = locked()
    assert len(pins) > 50
    for line in wanted:
        req = Requirement(line)
        name = canonicalize_name(req.name)
        assert name in pins, f"{req.name} is in pyproject.toml but not in requirements.lock: run make lock"
        assert req.specifier.contains(pins[name], prereleases=True), (
            f"requirements.lock pins {req.name}=={pins[name]}, outside pyproject.toml's {req.specifier}: run make lock")


def test_every_line_of_the_lock_is_a_hashed_exact_pin():
    text = (ROOT / "requirements.lock").read_text()
    entries = [line for line in text.splitlines() if line and not line[0].isspace() and not line.startswith("#")]
    assert entries and all(re.fullmatch(r"[A-Za-z0-9._-]+==\S+ \\", e) for e in entries), entries[:3]
    assert "einet" not in locked()  # the project itself is installed editable, not from an index
    assert "--index-url" not in text and "--find-links" not in text  # pip's own configuration says where
