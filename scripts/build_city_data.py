"""Build the bundled city file ``src/uavhitch/data/cities/coquimbo_main.json.gz``.

Reads AequilibraE's ``reference_files/coquimbo.zip`` (install with
``pip install --no-deps aequilibrae``; aequilibrae itself is never imported), keeps
the main roads of Coquimbo – La Serena, simplifies them and writes a compact,
deterministic gzip'd JSON (gzip mtime 0, sorted keys) with the node ids, projected
x/y, lon/lat, edges (length, highway class, travel time) and the GTFS bus patterns.

Usage::

    python scripts/build_city_data.py [--out PATH]
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from pathlib import Path

from uavhitch.network._coquimbo import file_sha256, find_coquimbo_zip, read_coquimbo
from uavhitch.network.cities import BUNDLED_FILE, build_coquimbo_payload

DEFAULT_OUT = (
    Path(__file__).resolve().parents[1] / "src" / "uavhitch" / "data" / "cities" / BUNDLED_FILE
)


def write_payload(payload: dict, out: Path) -> None:
    """Write a payload as deterministic gzip'd JSON."""
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    out.parent.mkdir(parents=True, exist_ok=True)
    with (
        open(out, "wb") as raw,
        gzip.GzipFile(fileobj=raw, mode="wb", mtime=0, filename="") as handle,
    ):
        handle.write(text.encode("utf-8"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output file")
    args = parser.parse_args(argv)
    source = find_coquimbo_zip()
    payload = build_coquimbo_payload(read_coquimbo(source), source_sha256=file_sha256(source))
    write_payload(payload, args.out)
    print(
        f"wrote {args.out} ({args.out.stat().st_size / 1024:.0f} KiB): "
        f"{len(payload['nodes']['id'])} nodes, {len(payload['edges']['u'])} edges, "
        f"{len(payload['bus_patterns'])} bus patterns"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
