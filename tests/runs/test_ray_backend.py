"""``run`` and ``report`` with ``--backend ray``: the local backend's files, byte for byte, on
the first :data:`FRAMES` shared frames; a frame that fails, a killed worker, an interrupted
driver; Ray missing.

One Ray instance (2 CPUs, loopback only) serves the module; ``-m "not ray"`` leaves it out.
"""

from __future__ import annotations

import ipaddress
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from cli_processes import descendants, sigint_as
from waiting import TIMEOUT_S

from fusion_core.cli import main
from fusion_core.runs import RunFolder
from fusion_core.runs.backend import RAY_INSTALL
from fusion_core.runs.ray_pool import start_local_ray

PROJECT_ROOT = Path(__file__).resolve().parents[2]

pytestmark = [pytest.mark.ray, pytest.mark.xdist_group("ray")]

#: how many of the shared frames the module's runs fuse: enough for an actor to be killed, or
#: the driver stopped, with frames done and frames still to do
FRAMES = 12


@pytest.fixture(scope="module")
def local_ray():
    """The Ray instance of this module's tests: 2 CPUs, on the loopback interface only."""
    ray = start_local_ray(cpus=2)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def run_args(kitti_root, models_dir):
    """``run``: YOLOv8n-seg 640 live and the clusters detector, 2 workers."""
    return [
        "run",
        str(kitti_root),
        "--camera",
        f"yolo:{models_dir / 'yolov8n-seg-640.onnx'}",
        "--lidar",
        "clusters",
        "--config",
        str(PROJECT_ROOT / "resources" / "configs" / "clusters.toml"),
        "--workers",
        "2",
    ]


@pytest.fixture(scope="module")
def first_frames(kitti_dataset) -> list[str]:
    """``--frames`` of the first :data:`FRAMES` shared frames."""
    return ["--frames", ",".join(kitti_dataset.frame_ids[:FRAMES])]


@pytest.fixture(scope="module")
def local_run(run_args, first_frames, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("local") / "run"
    assert main([*run_args, *first_frames, "--out", str(out)]) == 0
    assert len(RunFolder(out).frame_ids()) == FRAMES
    return out


def files_of(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` by its relative path, with its bytes."""
    files = sorted(p for p in root.rglob("*") if p.is_file())
    return {str(p.relative_to(root)): p.read_bytes() for p in files}


def frame_files(root: Path, frame_ids: list[str]) -> dict[str, bytes]:
    """:func:`files_of` the frames ``frame_ids``, and the manifest but its frame ids."""
    files = files_of(root)
    manifest = json.loads(files.pop("run.json"))
    del manifest["frame_ids"]
    kept = {name: data for name, data in files.items() if Path(name).stem in set(frame_ids)}
    return {**kept, "run.json": json.dumps(manifest).encode()}


def test_the_local_ray_instance_listens_on_loopback_only(local_ray):
    addresses = _listening_addresses([os.getpid(), *descendants(os.getpid())])
    assert addresses, "no Ray server found listening"
    assert all(_is_loopback(a) for a in addresses), addresses


def test_run_on_ray_writes_the_local_runs_files(
    local_ray, local_run, run_args, first_frames, tmp_path, capsys
):
    out = tmp_path / "run"
    assert main([*run_args, *first_frames, "--out", str(out), "--backend", "ray"]) == 0
    assert f"fused {FRAMES} frames" in capsys.readouterr().out
    assert files_of(out) == files_of(local_run)


def test_a_killed_worker_is_replaced_and_the_run_completes(
    local_ray, local_run, run_args, kitti_dataset, tmp_path
):
    """A frame actor's process is killed after 3 of 10 frames: its frames go to a fresh actor,
    and every frame's files are the undisturbed run's."""
    out, frame_ids = tmp_path / "run", kitti_dataset.frame_ids[:10]
    killed: list[int] = []
    job = (out, frame_ids, 3, killed)
    killer = threading.Thread(target=_kill_one_actor_after, args=job, daemon=True)
    killer.start()
    frames = ["--frames", ",".join(frame_ids), "--backend", "ray"]
    assert main([*run_args, "--out", str(out), *frames]) == 0
    killer.join()
    assert killed, "no worker was killed during the run"
    assert frame_files(out, frame_ids) == frame_files(local_run, frame_ids)


def test_an_interrupted_run_on_ray_is_completed_by_a_rerun(
    local_ray, local_run, run_args, kitti_dataset, tmp_path
):
    """The driver, on the module's instance through --ray-address, gets Ctrl-C (SIGINT) after 4
    of 12 frames; the rerun does the rest, and every frame's files are the undisturbed run's."""
    out, frame_ids = tmp_path / "run", kitti_dataset.frame_ids[:FRAMES]
    address = local_ray.get_runtime_context().gcs_address
    env = {**os.environ, "PYTHONPATH": str(PROJECT_ROOT), "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
    frames = ["--frames", ",".join(frame_ids), "--backend", "ray"]
    command = [sys.executable, "-m", "fusion_core.cli", *run_args, "--out", str(out), *frames]
    driver = subprocess.Popen(
        [*command, "--ray-address", address],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        preexec_fn=sigint_as(signal.SIG_DFL),
    )
    _wait_until_done(out, frame_ids, 4, driver)
    driver.send_signal(signal.SIGINT)
    _, stderr = driver.communicate(timeout=TIMEOUT_S)
    assert driver.returncode == 130, stderr.decode()
    assert 4 <= _done_frames(out, frame_ids) < 12
    assert main([*run_args, "--out", str(out), *frames]) == 0
    assert frame_files(out, frame_ids) == frame_files(local_run, frame_ids)


def test_a_frame_that_fails_on_ray_is_recorded_as_locally(
    local_ray, run_args, kitti_root, tmp_path
):
    """A truncated scan fails its frame alone, with the local run's record of it."""
    root = tmp_path / "kitti"
    for folder, suffix in (("image_2", ".png"), ("velodyne", ".bin"), ("calib", ".txt")):
        (root / folder).mkdir(parents=True)
        for name in (f"{frame_id}{suffix}" for frame_id in ("000004", "000005", "000006")):
            (root / folder / name).symlink_to(kitti_root / "training" / folder / name)
    scan = root / "velodyne" / "000005.bin"
    data = scan.read_bytes()
    scan.unlink()
    scan.write_bytes(data[:1000])  # 62.5 points
    args = [run_args[0], str(root), *run_args[2:]]
    runs = {}
    for backend in ("local", "ray"):
        out = tmp_path / backend
        assert main([*args, "--out", str(out), "--backend", backend]) == 1
        runs[backend] = files_of(out)
    [failed] = json.loads(runs["ray"]["run.json"])["failed"]
    assert failed["frame_id"] == "000005" and failed["file"] == str(scan)
    assert runs["ray"] == runs["local"]


def test_report_on_ray_writes_the_local_reports_files(local_ray, local_run, kitti_root, tmp_path):
    """Camera and bird's-eye views, evaluation, pages; the 3D view is left out for time."""

    def report(backend: str) -> dict[str, bytes]:
        out = tmp_path / backend
        args = ["report", str(kitti_root), "--results", str(local_run), "--out", str(out)]
        assert main([*args, "--workers", "2", "--no-3d", "--backend", backend]) == 0
        files = files_of(out)
        written = rb"<tr><td>written</td><td>[^<]*</td></tr>"  # the report's one timestamp
        files["index.html"] = re.sub(written, b"", files["index.html"])
        return files

    local = report("local")
    assert len([name for name in local if name.endswith(".html")]) > FRAMES
    assert report("ray") == local


def test_backend_ray_without_ray_says_how_to_install_it(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # as if not installed: no spec, no import
    args = ["run", str(tmp_path), "--camera", "yolo:m.onnx", "--lidar", "clusters"]
    assert main([*args, "--out", str(tmp_path / "out"), "--backend", "ray"]) == 2
    error = capsys.readouterr().err.strip()
    assert error.count("\n") == 0 and RAY_INSTALL in error


def test_a_ray_address_needs_the_ray_backend(tmp_path, capsys):
    args = ["report", str(tmp_path), "--results", str(tmp_path), "--out", str(tmp_path / "out")]
    assert main([*args, "--ray-address", "auto"]) == 2
    assert "only for the ray backend" in capsys.readouterr().err


def _kill_one_actor_after(out: Path, frame_ids, done: int, killed: list[int]) -> None:
    """Once ``done`` frames of ``out`` are done, SIGKILL one frame actor's process."""
    _wait_until_done(out, frame_ids, done)
    for pid in [os.getpid(), *descendants(os.getpid())]:
        if _command_line(pid).startswith("ray::FrameActor"):
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)
            return


def _done_frames(out: Path, frame_ids) -> int:
    folder = RunFolder.create(out)
    return sum(folder.frame_done(frame_id) for frame_id in frame_ids)


def _wait_until_done(out: Path, frame_ids, count: int, process=None, timeout_s=TIMEOUT_S) -> None:
    deadline = time.monotonic() + timeout_s
    while _done_frames(out, frame_ids) < count:
        assert process is None or process.poll() is None, "the run ended before it was stopped"
        assert time.monotonic() < deadline, f"fewer than {count} frames in {timeout_s} s"
        time.sleep(0.05)


def _command_line(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _listening_addresses(pids: list[int]) -> set[ipaddress.IPv4Address | ipaddress.IPv6Address]:
    """The local addresses of the TCP sockets the processes ``pids`` listen on."""
    inodes = set()
    for pid in pids:
        try:
            links = [os.readlink(fd) for fd in Path(f"/proc/{pid}/fd").iterdir()]
        except OSError:
            continue
        inodes |= {link[8:-1] for link in links if link.startswith("socket:[")}
    addresses = set()
    for table, decode in (("tcp", _ipv4), ("tcp6", _ipv6)):
        for line in Path(f"/proc/net/{table}").read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A" and fields[9] in inodes:  # 0A: LISTEN
                addresses.add(decode(fields[1].split(":")[0]))
    return addresses


def _ipv4(hex_address: str) -> ipaddress.IPv4Address:
    return ipaddress.IPv4Address(bytes.fromhex(hex_address)[::-1])


def _ipv6(hex_address: str) -> ipaddress.IPv6Address:
    raw = bytes.fromhex(hex_address)
    return ipaddress.IPv6Address(b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4)))


def _is_loopback(address) -> bool:
    mapped = getattr(address, "ipv4_mapped", None)
    return address.is_loopback or (mapped is not None and mapped.is_loopback)
