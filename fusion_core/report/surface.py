"""The index's what-if surface: the run decided again over its labelled frames with one of its
own settings moved at a time (``fusion-review whatif``), a plot per decidable key."""

from __future__ import annotations

from fusion_core.errors import InputFileError
from fusion_core.kitti import KittiDataset
from fusion_core.report import layout
from fusion_core.report.frame_job import ReportSetup
from fusion_core.report.html import image, text
from fusion_core.runs import RunFolder
from fusion_core.runs.backend import Backend
from fusion_core.whatif.plots import plot_surface
from fusion_core.whatif.surface import own_setting_sweeps
from fusion_core.whatif.sweep import what_ifs


def surface_section(
    setup: ReportSetup,
    run: RunFolder,
    dataset: KittiDataset,
    frame_ids: list[str],
    workers: int,
    backend: Backend,
) -> list[str]:
    """The what-if surface of the run's own settings over ``frame_ids`` (the frames with labels,
    at least one): a plot per decidable key (F1 along it) written into the report, or why there
    is none; the index's section."""
    labels_dir = setup.labels_dir or dataset.label_path(frame_ids[0])  # a sequence: label_02
    if setup.labels_dir is None and dataset.sequence is None:
        labels_dir = labels_dir.parent  # label_2/
    body = [
        "<h2>What-if: the run's own settings</h2>",
        f"<p>The run decided again over its {len(frame_ids)} frames with labels, one setting "
        "moved at a time around the run's value (dotted), without the detectors "
        "(<code>fusion-review whatif</code>): F1 per criterion and class.</p>",
    ]
    try:
        config = run.manifest().fusion_config()
        plots = []
        sweeps = own_setting_sweeps(config)
        results = what_ifs(
            run,
            labels_dir,
            [[sweep] for sweep in sweeps],
            frame_ids,
            workers=workers,
            backend=backend,
            dataset_root=setup.dataset_root,
        )
        for sweep, result in zip(sweeps, results, strict=True):
            name = f"whatif_{sweep.key}"
            plot_surface(result, sweep.key, setup.out / layout.plot(name))
            plots.append(image(layout.plot(name), sweep.key).markup)
    except InputFileError as error:
        return [*body[:1], f"<p>No what-if: {text(str(error))}.</p>"]
    return [*body, '<div class="plots">', *plots, "</div>"]
