"""Download YCB google_16k meshes into the folder layout sim.world.objects reads (<out>/<id>/textured.obj, ...).

Usage:
    python scripts/fetch_ycb.py                       # the paper's 15 objects with a google_16k model
    python scripts/fetch_ycb.py 006_mustard_bottle --out ~/ycb
Resumable (rerun after an interruption continues the partial download) and idempotent (objects already in
place are not downloaded again). Point QUICKGRASP_YCB at --out to use them.
"""

from __future__ import annotations

import logging
import sys
from dataclasses import dataclass
from pathlib import Path

from quickgrasp.exitcodes import EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_OK
from quickgrasp.usage import OneLineParser
from sim.errors import SimError, exit_code
from sim.world.ycb import ycb_dir
from sim.world.ycb_fetch import DEFAULT_BASE_URL, FETCH_OBJECTS, MESH_TYPES, fetch_objects


@dataclass(frozen=True)
class Args:
    object_ids: tuple[str, ...]
    out: Path
    base_url: str
    mesh_type: str
    retries: int
    timeout: float
    progress: bool


def parse_args(argv: list[str] | None = None) -> Args:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("object_ids", nargs="*", help="YCB ids, e.g. 006_mustard_bottle (default: the paper's set)")
    parser.add_argument(
        "--out", type=Path, default=None, help="destination folder (default: QUICKGRASP_YCB or ../shared/ycb)"
    )
    parser.add_argument("--base-url", default=DEFAULT_BASE_URL, help=f"YCB data root (default {DEFAULT_BASE_URL})")
    parser.add_argument("--type", dest="mesh_type", default="google_16k", choices=MESH_TYPES)
    parser.add_argument("--retries", type=int, default=2, help="resume attempts after a dropped connection")
    parser.add_argument("--timeout", type=float, default=60.0, help="socket timeout [s]")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    ns = parser.parse_args(argv)
    if ns.retries < 0 or ns.timeout <= 0:
        parser.error("--retries must be >= 0 and --timeout > 0")
    return Args(
        object_ids=tuple(ns.object_ids) or FETCH_OBJECTS,
        out=(ns.out if ns.out is not None else ycb_dir()).expanduser(),
        base_url=ns.base_url,
        mesh_type=ns.mesh_type,
        retries=ns.retries,
        timeout=ns.timeout,
        progress=not ns.no_progress,
    )


def _tqdm_progress(label: str, have: int, total: int | None):
    from tqdm import tqdm

    bar = tqdm(total=total, initial=have, unit="B", unit_scale=True, unit_divisor=1024, desc=label, leave=False)

    def update(n: int) -> None:
        bar.update(n)
        if total is not None and bar.n >= total:
            bar.close()

    return update


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=logging.CRITICAL, format="%(message)s")  # failures are printed below
    try:
        results = fetch_objects(
            args.object_ids, args.out, base_url=args.base_url, mesh_type=args.mesh_type, retries=args.retries,
            timeout=args.timeout, progress=_tqdm_progress if args.progress else None,
        )  # fmt: skip
    except SimError as exc:
        print(f"fetch_ycb: error: {exc}", file=sys.stderr)
        return exit_code(exc)
    except KeyboardInterrupt:
        print("fetch_ycb: interrupted; partial downloads are kept, run again to resume.", file=sys.stderr)
        return EXIT_INTERRUPTED
    for r in results:
        if r.status == "failed":
            print(f"{r.object_id:24s} failed     {r.error}", file=sys.stderr)
            continue
        note = f"{r.bytes_downloaded / 1e6:.1f} MB" if r.status == "downloaded" else "nothing to do"
        print(f"{r.object_id:24s} {r.status:10s} {note:14s} {r.folder}")
    got = sum(r.status == "downloaded" for r in results)
    present = sum(r.status == "present" for r in results)
    failed = [r.object_id for r in results if r.status == "failed"]
    print(f"{got} downloaded, {present} already present, {len(failed)} failed, in {args.out}")
    if failed:
        print(f"fetch_ycb: error: could not fetch {', '.join(failed)} (see above); rerun to resume.", file=sys.stderr)
        return EXIT_FAILURE
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
