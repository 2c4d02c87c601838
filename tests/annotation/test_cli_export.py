"""``fusion-review export``: every frame of the run or none, put in place whole, an earlier
export replaced only when asked."""

from __future__ import annotations

from fusion_core.annotation import operations as ops
from fusion_core.annotation.review_file import review_path
from fusion_core.annotation.session import ReviewSession
from fusion_core.cli import main


def _export(run, out, *more: str) -> int:
    return main(["export", str(run), "--format", "kitti", "--out", str(out), *more])


def _review(run, frame_id: str) -> None:
    with ReviewSession.open(run, frame_id, annotator="alice") as session:
        session.apply(ops.Reject(0))


def test_a_frame_of_the_run_without_its_record_is_named_and_nothing_is_exported(
    run_copy, tmp_path, capsys
):
    _review(run_copy, "000008")
    (run_copy / "frames" / "000008.json").unlink()
    assert _export(run_copy, tmp_path / "out") == 2
    error = capsys.readouterr().err
    assert f"{run_copy / 'frames' / '000008.json'}: missing: frame 000008 (reviewed)" in error
    assert "nothing was exported" in error
    assert not (tmp_path / "out").exists()

    review_path(run_copy, "000008").unlink()  # no review left: still a frame run.json lists
    assert _export(run_copy, tmp_path / "out") == 2
    assert "frame 000008 (listed in run.json)" in capsys.readouterr().err


def test_an_earlier_export_is_refused_or_replaced_entirely(run_copy, tmp_path, capsys):
    out = tmp_path / "out"
    (out / "label_2").mkdir(parents=True)
    (out / "label_2" / "000024.txt").write_text("Car 0 0 0 1 1 2 2 1.5 1.6 3.9 1 1.6 10 0\n")
    assert _export(run_copy, out) == 2
    assert "holds an earlier export; give --force" in capsys.readouterr().err
    assert sorted(p.name for p in (out / "label_2").iterdir()) == ["000024.txt"]

    assert _export(run_copy, out, "--force") == 0
    assert sorted(p.name for p in (out / "label_2").iterdir()) == ["000008.txt", "000010.txt"]
    assert sorted(p.name for p in out.iterdir()) == ["label_2"]  # nothing aside left

    openlabel = ["export", str(run_copy), "--format", "openlabel", "--out", str(out)]
    assert main(openlabel) == 0
    assert main(openlabel) == 2  # an openlabel.json is there now
    assert main([*openlabel, "--force"]) == 0


def test_an_export_that_fails_half_way_writes_nothing(run_copy, tmp_path, capsys):
    _review(run_copy, "000010")
    review_path(run_copy, "000010").write_text('{"schema": "fusion-review/review", "vers')
    out = tmp_path / "out"
    assert _export(run_copy, out) == 2
    assert f"{review_path(run_copy, '000010')}:" in capsys.readouterr().err
    assert not (out / "label_2").exists()
    assert not out.exists() or not any(out.iterdir())  # nothing left aside either

    earlier = out / "label_2" / "000008.txt"
    earlier.parent.mkdir(parents=True)
    earlier.write_text("an earlier export\n")
    assert _export(run_copy, out, "--force") == 2
    assert [p.name for p in (out / "label_2").iterdir()] == ["000008.txt"]
    assert earlier.read_text() == "an earlier export\n"
    assert sorted(p.name for p in out.iterdir()) == ["label_2"]
