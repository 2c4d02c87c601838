"""Write resources/sample_manifest.csv from the sample pack's SOURCES.csv files.

Usage: python scripts/make_sample_manifest.py [SHARED_DIR]   (default: ../shared)

Each manifest row: the file's path relative to the pack, its size and sha256, the raw GitHub URL
of the public repository file that holds the same bytes, and ``line_ends`` ("crlf" where that
repository stores a text file with CRLF line ends: the downloader converts it to LF before
checking). Files with no byte-identical public source get an empty URL.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[1]
MANIFEST = PROJECT_ROOT / "resources" / "sample_manifest.csv"
SOURCES = ("kitti/SOURCES.csv", "models/SOURCES.csv")
#: Repositories that store KITTI text files with CRLF line ends.
CRLF_REPOS = {"WenyiZhang0311/kitti_tiny_3d"}
COLUMNS = ("path", "bytes", "sha256", "url", "line_ends")


def manifest_row(source: dict[str, str]) -> dict[str, str]:
    """One manifest row from one SOURCES.csv row."""
    as_published = source.get("note", "as published").strip() in ("", "as published")
    url = (
        f"https://raw.githubusercontent.com/{source['github_repo']}/{source['commit']}/"
        f"{source['path_in_repo']}"
        if as_published
        else ""
    )
    crlf = source["github_repo"] in CRLF_REPOS and source["path"].endswith(".txt")
    return {
        "path": source["path"],
        "bytes": source["bytes"],
        "sha256": source["sha256"],
        "url": url,
        "line_ends": "crlf" if crlf else "",
    }


def main(argv: list[str]) -> int:
    shared = Path(argv[0]) if argv else PROJECT_ROOT.parent / "shared"
    rows = []
    for name in SOURCES:
        with open(shared / name, newline="", encoding="utf-8") as handle:
            rows.extend(manifest_row(row) for row in csv.DictReader(handle))
    rows.sort(key=lambda row: row["path"])
    MANIFEST.parent.mkdir(parents=True, exist_ok=True)
    with open(MANIFEST, "w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    unavailable = [row["path"] for row in rows if not row["url"]]
    print(f"{MANIFEST}: {len(rows)} files; no public source for: {', '.join(unavailable) or '-'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
