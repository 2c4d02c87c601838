"""A sequence run's ``tracks.json`` (:class:`SequenceTracks`): what its sequence pass
(:mod:`.sequence_pass`) found, for the report's sequence page, the findings and ``whatif``.

The tracks of the decisions with their provenance, the ego path, every candidate's temporal
evidence (what the rule read, so that it decides again exactly under other settings) and the
rule's calls; docs/formats.md, "Sequence tracks".
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fusion_core.config import TemporalConfig
from fusion_core.errors import InputFileError
from fusion_core.io_utils import read_json_object
from fusion_core.runs.folder import RunFolder
from fusion_core.settings import from_dict, to_dict
from fusion_core.tracking import TrackerConfig
from fusion_core.tracking.temporal import Neighbour, TemporalEvidence

FORMAT_VERSION = 1


@dataclass(frozen=True, slots=True)
class TrackSummary:
    """One track of the decisions: its sequence ``frames`` (hits), the ``object_ids`` of its
    objects there, the ``rules`` that made them, its ``missed`` frames (gaps and coasting),
    the frames where its object is a ``flicker``, and ``world_xy`` (hits, 2) the objects'
    centres on the ground, world frame (velo of the drive's frame 0: x forward, y left, m)."""

    track_id: int
    class_name: str
    frames: tuple[int, ...]
    object_ids: tuple[int, ...]
    rules: tuple[str, ...]
    missed: tuple[int, ...]
    flickers: tuple[int, ...]
    world_xy: np.ndarray


@dataclass(frozen=True, slots=True)
class CallRecord:
    """One call of the temporal rule: ``rule`` (``track-confirmed`` or ``flicker``), the
    sequence ``frame``, the object it made or names (``object_id``, ``track_id`` of the
    decisions' tracks, None where none holds it) and the ``frames`` it rests on."""

    rule: str
    frame: int
    object_id: int
    track_id: int | None
    frames: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class SequenceTracks:
    """``tracks.json`` of a sequence run: the frames tracked (sequence indices), the tracker
    and temporal settings, the tracks, the ego path ``ego_xy`` ((T, 2), world frame), each
    candidate's temporal evidence and the rule's calls."""

    sequence: str
    frames: tuple[int, ...]
    tracker: TrackerConfig
    temporal: TemporalConfig
    tracks: tuple[TrackSummary, ...]
    ego_xy: np.ndarray
    evidence: tuple[TemporalEvidence, ...]
    calls: tuple[CallRecord, ...]

    def track_of(self, frame: int, object_id: int) -> int | None:
        """The track of object ``object_id`` of sequence frame ``frame``, if any."""
        for t in self.tracks:
            for f, o in zip(t.frames, t.object_ids, strict=True):
                if f == frame and o == object_id:
                    return t.track_id
        return None

    def to_json(self) -> str:
        data = {
            "format_version": FORMAT_VERSION,
            "sequence": self.sequence,
            "frames": list(self.frames),
            "tracker": to_dict(self.tracker),
            "temporal": to_dict(self.temporal),
            "ego_xy": np.round(self.ego_xy, 3).tolist(),
            "tracks": [
                {
                    "track_id": t.track_id,
                    "class_name": t.class_name,
                    "frames": list(t.frames),
                    "object_ids": list(t.object_ids),
                    "rules": list(t.rules),
                    "missed": list(t.missed),
                    "flickers": list(t.flickers),
                    "world_xy": np.round(t.world_xy, 3).tolist(),
                }
                for t in self.tracks
            ],
            "calls": [
                {
                    "rule": c.rule,
                    "frame": c.frame,
                    "object_id": c.object_id,
                    "track_id": c.track_id,
                    "frames": list(c.frames),
                }
                for c in self.calls
            ],
            "evidence": [_evidence_to_dict(e) for e in self.evidence],
        }
        return json.dumps(data, indent=1) + "\n"

    @classmethod
    def read(cls, path: str | Path) -> SequenceTracks:
        """The ``tracks.json`` at ``path``; :class:`InputFileError` naming what is wrong."""
        data = read_json_object(path)
        try:
            if data.get("format_version") != FORMAT_VERSION:
                raise ValueError(f"format_version {data.get('format_version')!r}")
            return cls(
                str(data["sequence"]),
                tuple(int(f) for f in data["frames"]),
                from_dict(TrackerConfig, data["tracker"], source=path),
                from_dict(TemporalConfig, data["temporal"], source=path),
                tuple(
                    TrackSummary(
                        int(t["track_id"]),
                        str(t["class_name"]),
                        tuple(int(f) for f in t["frames"]),
                        tuple(int(o) for o in t["object_ids"]),
                        tuple(str(r) for r in t["rules"]),
                        tuple(int(f) for f in t["missed"]),
                        tuple(int(f) for f in t["flickers"]),
                        np.array(t["world_xy"], np.float64).reshape(-1, 2),
                    )
                    for t in data["tracks"]
                ),
                np.array(data["ego_xy"], np.float64).reshape(-1, 2),
                tuple(_evidence_from_dict(e) for e in data["evidence"]),
                tuple(
                    CallRecord(
                        str(c["rule"]),
                        int(c["frame"]),
                        int(c["object_id"]),
                        None if c["track_id"] is None else int(c["track_id"]),
                        tuple(int(f) for f in c["frames"]),
                    )
                    for c in data["calls"]
                ),
            )
        except (AttributeError, KeyError, TypeError, ValueError) as exc:
            raise InputFileError(path, f"not a tracks file ({type(exc).__name__}: {exc})") from None


def read_tracks(folder: RunFolder) -> SequenceTracks | None:
    """The run's ``tracks.json``; None where the run has none (object frames, a pass not
    done)."""
    path = folder.tracks_path
    return SequenceTracks.read(path) if path.is_file() else None


def _evidence_to_dict(e: TemporalEvidence) -> dict:
    return {
        "frame": e.frame,
        "index": e.index,
        "kept": e.kept,
        "track_id": e.track_id,
        "neighbours": [[n.offset_s, n.frame, n.probability, n.kept] for n in e.neighbours],
        "frames_near": [[offset, f] for offset, f in e.frames_near],
    }


def _evidence_from_dict(d: dict) -> TemporalEvidence:
    return TemporalEvidence(
        int(d["frame"]),
        int(d["index"]),
        bool(d["kept"]),
        int(d["track_id"]),
        tuple(Neighbour(float(o), int(f), float(p), bool(k)) for o, f, p, k in d["neighbours"]),
        tuple((float(o), int(f)) for o, f in d["frames_near"]),
    )
