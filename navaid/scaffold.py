"""``navaid plugin new NAME --kind ...``: scaffolds a pip-installable third-party plugin package.

The package has a ``pyproject.toml`` with the ``navaid`` entry point, the plugin class with a
documented ``Config``, a README, and a test that runs the plugin in a profile with the pytest
plugin's fixtures (``navaid_run``, ``navaid_conformance``). Every generated plugin works as it is,
so the author starts from something that runs and changes its body.
"""

from __future__ import annotations

import keyword
import re
from pathlib import Path

__all__ = ["scaffold", "KINDS"]

KINDS = ("sensor", "estimator", "scene", "output")

_BODIES = {
    "sensor": '''
class {cls}Config(PluginConfig):
    frames: int = Field(30, ge=1, le=100000, description="frames to produce (count, 1-100000)")
    distance_m: float = Field(2.0, gt=0.1, le=20, description="distance of the synthetic wall in front of the camera (m, 0.1-20]")


class {cls}(Sensor):
    """Synthetic frames of a flat wall ahead (replace read() with your device's capture)."""

    name = "{name}"
    Config = {cls}Config
    provides = ("color", "depth")
    live = False

    def open(self):
        self._next = 0
        self._intrinsics = Intrinsics(width=160, height=120, fx=130.0, fy=130.0, cx=79.5, cy=59.5)

    def expected_frames(self):
        return self.config.frames

    def read(self):
        if self._next >= self.config.frames:
            return None
        k = self._next
        self._next += 1
        h, w = self._intrinsics.height, self._intrinsics.width
        color = np.zeros((h, w, 3), np.uint8)
        color[..., 1] = (np.arange(w, dtype=np.uint16)[None, :] + 4 * k) % 256
        depth = np.full((h, w), self.config.distance_m, np.float32)
        return Frame(index=k, timestamp=k / 30.0, receive_time=time.time(), intrinsics=self._intrinsics, color=color, depth=depth)
''',
    "estimator": '''
class {cls}Config(PluginConfig):
    speed_m_s: float = Field(0.0, ge=0, le=5, description="assumed forward speed along the camera's z axis (m/s, 0-5)")


class {cls}(Estimator):
    """Constant-velocity pose along the optical axis (replace process() with your estimator)."""

    name = "{name}"
    Config = {cls}Config
    needs = ("depth",)
    provides = ("pose",)

    def open(self):
        self._t0 = None

    def process(self, state):
        if self._t0 is None:
            self._t0 = state.timestamp
        pose = np.eye(4)
        pose[2, 3] = self.config.speed_m_s * (state.timestamp - self._t0)
        return {{"pose": pose}}
''',
    "scene": '''
class {cls}Config(PluginConfig):
    max_range_m: float = Field(4.0, gt=0, le=20, description="depths beyond this are ignored (m, 0-20]")


class {cls}(Scene):
    """Median depth of the valid pixels (replace process() with your scene analysis)."""

    name = "{name}"
    Config = {cls}Config
    needs = ("depth",)
    provides = ("{module}.median_depth_m",)

    def process(self, state):
        depth = state.frame.depth
        valid = depth[(depth > 0) & (depth <= self.config.max_range_m)]
        return {{"{module}.median_depth_m": float(np.median(valid)) if valid.size else None}}
''',
    "output": '''
class {cls}Config(PluginConfig):
    filename: str = Field("{module}.csv", min_length=1, description="CSV file written in the run's output folder (file name)")


class {cls}(Output):
    """Writes one CSV line per frame: frame, timestamp, median depth (replace emit())."""

    name = "{name}"
    Config = {cls}Config
    needs = ("depth",)

    def open(self):
        path = self.context.path(self.config.filename)
        self._file = open(path, "w") if path is not None else None
        if self._file is not None:
            self._file.write("frame,timestamp,median_depth_m\\n")

    def emit(self, state):
        if self._file is None:
            return None
        depth = state.frame.depth
        valid = depth[depth > 0]
        median = float(np.median(valid)) if valid.size else float("nan")
        self._file.write(f"{{state.frame.index}},{{state.timestamp:.6f}},{{median:.4f}}\\n")
        return None

    def _close(self):
        if self._file is not None:
            self._file.close()
''',
}

_IMPORTS = {
    "sensor": "import time\n\nimport numpy as np\nfrom pydantic import Field\n\nfrom navaid import Frame, Intrinsics, PluginConfig, Sensor, hookimpl",
    "estimator": "import numpy as np\nfrom pydantic import Field\n\nfrom navaid import Estimator, PluginConfig, hookimpl",
    "scene": "import numpy as np\nfrom pydantic import Field\n\nfrom navaid import PluginConfig, Scene, hookimpl",
    "output": "import numpy as np\nfrom pydantic import Field\n\nfrom navaid import Output, PluginConfig, hookimpl",
}

_MODULE = '''"""navaid {kind} plugin `{name}`."""

from __future__ import annotations

{imports}

__all__ = ["{cls}"]

{body}

@hookimpl
def navaid_register_plugins(register):
    register({cls})
'''

_PYPROJECT = '''[build-system]
requires = ["setuptools>=68"]
build-backend = "setuptools.build_meta"

[project]
name = "{dist}"
version = "0.1.0"
description = "navaid {kind} plugin {name}"
requires-python = ">=3.11"
dependencies = ["navaid"]

[project.entry-points.navaid]
{name} = "{module}"

[tool.setuptools]
packages = ["{module}"]
'''

_TEST = {
    "sensor": None,
    "other": '{{"plugin": "{name}", "frames": 8}}',
}

_TEST = '''"""Tests of the `{name}` plugin with navaid's pytest plugin (loaded automatically)."""

PROFILE = {profile}


def test_runs_in_a_profile(navaid_run):
    result = navaid_run(PROFILE)
    assert result.exit_code == 0
    assert result.report["frames"] == 8
    assert result.report["error_counts"] == {{}}


def test_honours_the_navaid_contract(navaid_conformance):
    navaid_conformance("{name}", PROFILE)
'''

_README = '''# {dist}

A navaid {kind} plugin, `{name}`. Install it next to navaid and it appears in `navaid plugins`:

    pip install .
    navaid plugins

Use it in a profile:

```yaml
{profile_yaml}
```

Test it: `pip install pytest && pytest tests`.
'''


def _class_name(name: str) -> str:
    return "".join(part.capitalize() for part in name.split("-"))


def scaffold(name: str, kind: str, directory: Path) -> Path:
    """Write the package for plugin ``name`` of ``kind`` into ``directory/navaid-NAME``; returns
    that folder. ValueError for a bad name or kind, FileExistsError when the folder exists."""
    if not re.fullmatch(r"[a-z][a-z0-9]*(-[a-z0-9]+)*", name):
        raise ValueError(f"plugin name {name!r} is not kebab-case (lowercase words joined by '-', e.g. door-finder)")
    if kind not in KINDS:
        raise ValueError(f"kind {kind!r} is not one of {', '.join(KINDS)}")
    module = "navaid_" + name.replace("-", "_")
    if keyword.iskeyword(module):
        raise ValueError(f"{module} is a Python keyword")
    cls = _class_name(name)
    dist = f"navaid-{name}"
    root = Path(directory) / dist
    if root.exists():
        raise FileExistsError(f"{root} already exists")
    if kind == "sensor":
        profile = f'{{"name": "{name}-test", "sensor": {{"plugin": "{name}", "frames": 8}}}}'
        profile_yaml = f"name: {name}-demo\nsensor: {{plugin: {name}, frames: 30}}"
    else:
        key = {"estimator": "estimators", "scene": "scene", "output": "outputs"}[kind]
        profile = (
            f'{{"name": "{name}-test", "sensor": {{"plugin": "sim", "scene": "corridor", "frames": 8}}, '
            f'"{key}": [{{"plugin": "{name}"}}]}}'
        )
        profile_yaml = f"name: {name}-demo\nsensor: {{plugin: sim, scene: corridor}}\n{key}: [{{plugin: {name}}}]"
    (root / module).mkdir(parents=True)
    (root / "tests").mkdir()
    body = _BODIES[kind].format(cls=cls, name=name, module=name.replace("-", "_"))
    (root / module / "__init__.py").write_text(_MODULE.format(kind=kind, name=name, cls=cls, body=body, imports=_IMPORTS[kind]))
    (root / "pyproject.toml").write_text(_PYPROJECT.format(dist=dist, kind=kind, name=name, module=module))
    (root / "tests" / f"test_{module}.py").write_text(_TEST.format(name=name, profile=profile))
    (root / "README.md").write_text(_README.format(dist=dist, kind=kind, name=name, profile_yaml=profile_yaml))
    return root
