"""Shrink the PNG figures that are committed (plotters writes 24-bit RGB, ~0.6 MB for a line chart).

Re-encodes each PNG given (or every PNG under each folder given) with an adaptive 64-colour
palette, which keeps the charts' few flat colours and text as they were and cuts the file
about 15×. Files already palette-encoded are left alone.

    .venv/bin/python scripts/shrink_png.py models/policies/servicer-baseline results/paper001-servicer
"""

import pathlib
import sys

from PIL import Image


def shrink(path: pathlib.Path) -> tuple[int, int]:
    before = path.stat().st_size
    with Image.open(path) as im:
        if im.mode == "P":
            return before, before
        small = im.convert("RGB").quantize(colors=64, method=Image.Quantize.MEDIANCUT)
    small.save(path, optimize=True)
    return before, path.stat().st_size


def main(args: list[str]) -> None:
    if not args:
        sys.exit(__doc__)
    files = []
    for a in map(pathlib.Path, args):
        files += sorted(a.rglob("*.png")) if a.is_dir() else [a]
    total = [0, 0]
    for f in files:
        b, s = shrink(f)
        total[0] += b
        total[1] += s
    print(f"{len(files)} PNGs: {total[0] / 1e6:.1f} MB -> {total[1] / 1e6:.1f} MB")


if __name__ == "__main__":
    main(sys.argv[1:])
