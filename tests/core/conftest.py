from __future__ import annotations

from pathlib import Path

import pytest


def make_distribution(root: Path, name: str, entry_points: dict[str, str]) -> Path:
    """A minimal installed distribution (dist-info) in ``root`` declaring navaid entry points;
    put ``root`` on PYTHONPATH to install it."""
    dist = root / f"{name.replace('-', '_')}-0.1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    lines = "".join(f"{k} = {v}\n" for k, v in entry_points.items())
    (dist / "entry_points.txt").write_text(f"[navaid]\n{lines}")
    return dist


@pytest.fixture
def memory_registry():
    from navaid.registry import Registry
    from tests.core import memory_plugins

    memory_plugins.CountingOutput.instances.clear()
    return Registry.from_modules(memory_plugins)
