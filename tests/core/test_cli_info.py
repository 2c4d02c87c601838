"""``fusion-review info`` on the sample data and on bad datasets."""

from __future__ import annotations

import shutil
import subprocess
import sys
from collections import Counter

import cv2
import numpy as np
import pytest
from waiting import TIMEOUT_S

from fusion_core.cli import main
from fusion_core.cli.info import DEEP_CHECK, HEADER_CHECK

RUN_CLI = "import sys; from fusion_core.cli import main; sys.exit(main())"


def info(capsys, *args):
    code = main(["info", *args])
    out, err = capsys.readouterr()
    return code, out, err


def table(out):
    """The printed rows as {label: value}."""
    return dict(line.strip().split("  ", 1) for line in out.splitlines())


def test_info_on_the_sample_data(capsys, monkeypatch, kitti_root):
    monkeypatch.setenv("FUSION_REVIEW_DATA", str(kitti_root.parent))
    code, out, err = info(capsys)
    assert code == 0 and err == ""
    rows = {label: value.strip() for label, value in table(out).items()}
    assert rows["frames"] == "33"
    assert rows["in val"].startswith("16 (of ")
    assert rows["in train"].startswith("17 (of ")
    labels = Counter(
        line.split()[0]
        for path in (kitti_root / "training" / "label_2").glob("*.txt")
        for line in path.read_text().splitlines()
        if line.strip()
    )
    assert {name: int(rows[name]) for name in labels} == labels
    sizes = [p.stat().st_size // 16 for p in (kitti_root / "training" / "velodyne").glob("*.bin")]
    expected = f"min {min(sizes)}, median {int(np.median(sizes))}, max {max(sizes)}"
    assert rows["points per frame"] == expected
    shapes = Counter(
        cv2.imread(str(p)).shape[1::-1] for p in (kitti_root / "training" / "image_2").glob("*.png")
    )
    assert rows["image sizes"] == ", ".join(
        f"{w}x{h} ({n})" for (w, h), n in sorted(shapes.items(), key=lambda item: item[0][::-1])
    )


def test_info_with_a_split(capsys, kitti_root):
    code, out, _ = info(capsys, str(kitti_root), "--split", "val")
    rows = {label: value.strip() for label, value in table(out).items()}
    assert code == 0 and rows["frames"] == "16" and rows["in train"].startswith("0 ")


def drop_last_value(path, prefix):
    """Remove the last value of the first line starting with ``prefix``."""
    lines = path.read_text().splitlines()
    number = next(i for i, line in enumerate(lines) if line.startswith(prefix))
    lines[number] = lines[number].rsplit(" ", 1)[0]
    path.write_text("\n".join(lines) + "\n")


def replace_first_value(path, prefix, text):
    """Put ``text`` in place of the first value of the line starting with ``prefix``."""
    lines = path.read_text().splitlines()
    number = next(i for i, line in enumerate(lines) if line.startswith(prefix))
    key, *values = lines[number].split(" ")
    lines[number] = " ".join([key, text, *values[1:]])
    path.write_text("\n".join(lines) + "\n")


def directory_in_place(path):
    path.unlink()
    path.mkdir()


# how to break frame 000001 of a copy, and the file the error must name
BREAKAGES = {
    "truncated scan": ("velodyne/000001.bin", lambda p: p.write_bytes(p.read_bytes()[:-4])),
    "calib missing a key": (
        "calib/000001.txt",
        lambda p: p.write_text(
            "".join(line for line in p.open() if not line.startswith("R0_rect"))
        ),
    ),
    "calib short of a value": ("calib/000001.txt", lambda p: drop_last_value(p, "P2:")),
    "calib with a NaN": ("calib/000001.txt", lambda p: replace_first_value(p, "P2:", "nan")),
    "a directory named like a scan": ("velodyne/000001.bin", directory_in_place),
    "label short of a field": ("label_2/000001.txt", lambda p: drop_last_value(p, "")),
    "missing image": ("image_2/000001.png", lambda p: p.unlink()),
    "undecodable image": ("image_2/000001.png", lambda p: p.write_bytes(b"not an image")),
}


@pytest.fixture(params=sorted(BREAKAGES))
def broken_dataset(request, kitti_root, tmp_path):
    """A copy of two frames' files with frame 000001 broken one way: (folder, broken file)."""
    copy_two_frames(kitti_root, tmp_path)
    name, breakage = BREAKAGES[request.param]
    breakage(tmp_path / name)
    return tmp_path, tmp_path / name


def copy_two_frames(kitti_root, tmp_path):
    """Frames 000000 and 000001's files copied into ``tmp_path``, writable."""
    training = kitti_root / "training"
    for folder, suffix in (
        ("calib", "txt"),
        ("velodyne", "bin"),
        ("label_2", "txt"),
        ("image_2", "png"),
    ):
        (tmp_path / folder).mkdir()
        for frame_id in ("000000", "000001"):
            shutil.copy(training / folder / f"{frame_id}.{suffix}", tmp_path / folder)
            (tmp_path / folder / f"{frame_id}.{suffix}").chmod(0o644)


def test_bad_input_is_one_line_and_a_nonzero_exit(broken_dataset):
    root, broken = broken_dataset
    result = subprocess.run(
        [sys.executable, "-c", RUN_CLI, "info", str(root)],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    assert result.returncode != 0
    assert result.stdout == ""
    assert len(result.stderr.splitlines()) == 1
    assert "Traceback" not in result.stderr
    assert result.stderr.startswith(f"fusion-review: error: {broken}")


def test_a_truncated_image_passes_the_header_check_and_fails_deep(kitti_root, tmp_path, capsys):
    copy_two_frames(kitti_root, tmp_path)
    image = tmp_path / "image_2" / "000001.png"
    image.write_bytes(image.read_bytes()[: image.stat().st_size // 2])
    code, out, _ = info(capsys, str(tmp_path))
    assert code == 0 and table(out)["checked"].strip() == HEADER_CHECK
    assert "PNG header" in HEADER_CHECK and "--deep" in HEADER_CHECK
    code, out, err = info(capsys, str(tmp_path), "--deep")
    assert code == 2 and out == ""
    assert (
        err
        == f"fusion-review: error: {image}: cannot decode the image (expected a PNG or JPEG file)\n"
    )


def test_deep_info_reads_every_file_of_the_sample_frames(kitti_root, capsys):
    code, out, err = info(capsys, str(kitti_root), "--deep")
    assert code == 0 and err == ""
    assert table(out)["checked"].strip() == DEEP_CHECK


@pytest.mark.parametrize(
    "args, named",
    [
        (["{tmp}/nowhere"], "{tmp}/nowhere"),
        (["{kitti}", "--split", "nosuch"], "nosuch.txt"),
        (["{kitti}", "--split", "{tmp}/split.txt"], "{tmp}/split.txt:2"),
    ],
)
def test_bad_dataset_arguments(capsys, kitti_root, tmp_path, args, named):
    (tmp_path / "split.txt").write_text("000001\nframe-two\n")
    fill = {"tmp": tmp_path, "kitti": kitti_root}
    code, out, err = info(capsys, *(a.format(**fill) for a in args))
    assert code == 2 and out == ""
    assert err.startswith("fusion-review: error: ") and err.count("\n") == 1
    assert named.format(**fill) in err
