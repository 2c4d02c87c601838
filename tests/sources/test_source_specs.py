"""Source spec strings: what a mistyped, misplaced or incomplete spec reports."""

from __future__ import annotations

import subprocess
import sys

import pytest

from fusion_core.errors import ConfigError
from fusion_core.sources import camera_source, lidar_source


@pytest.mark.parametrize(
    "build, spec, problem",
    [
        (camera_source, "nope:x", "unknown camera source 'nope'; expected one of yolo, file2d"),
        (lidar_source, "", "unknown lidar source ''; expected one of pointpillars, file3d"),
        (camera_source, "pointpillars:m.onnx", "'pointpillars' is a lidar source, not a camera"),
        (lidar_source, "yolo:m.onnx", "'yolo' is a camera source, not a lidar one"),
        (camera_source, "yolo", "expected 'yolo:PATH.onnx'"),
        (camera_source, "file2d:", "expected 'file2d:DIR'"),
        (lidar_source, "file3d:kitty=DIR", "unknown box file format 'kitty'"),
    ],
)
def test_bad_specs_are_config_errors_naming_the_spec(build, spec, problem):
    with pytest.raises(ConfigError) as error:
        build(spec)
    assert str(error.value).startswith(f"source spec '{spec.partition(':')[0]}")
    assert problem in str(error.value)


def test_naming_the_sources_imports_none_of_them():
    """The registry imports a source's module (ONNX Runtime, OpenCV, SciPy) only to build it."""
    code = (
        "import sys\n"
        "from fusion_core.sources import CAMERA_SOURCES, LIDAR_SOURCES, lidar_source\n"
        "heavy = ['onnxruntime', 'cv2', 'scipy.ndimage', 'fusion_core.sources.yolo_seg']\n"
        "print(sorted(m for m in heavy if m in sys.modules))\n"
        "lidar_source('clusters')\n"
        "print('fusion_core.sources.clusters' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split("\n")[:2] == ["[]", "True"]
