"""Tiles the milestone heatmaps of a schedule (MILESTONES/NN-NAME/reward_heatmap_baseline.png,
in stage order) into one figure, each under its stage's name, as paper 000's Fig. 5 b-h.

    python tools/capsule_heatmap_montage.py results/paper000-capsule/guided/milestones OUT.png
"""
import pathlib
import sys

from PIL import Image, ImageDraw


def main() -> None:
    folder, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    tiles = [(d.name, Image.open(d / "reward_heatmap_baseline.png").convert("RGB"))
             for d in sorted(folder.iterdir()) if (d / "reward_heatmap_baseline.png").is_file()]
    if not tiles:
        sys.exit(f"no heatmaps under {folder}")
    w, h = tiles[0][1].size
    cols = min(4, len(tiles))
    rows = -(-len(tiles) // cols)
    label = 28
    sheet = Image.new("RGB", (cols * w, rows * (h + label)), "white")
    draw = ImageDraw.Draw(sheet)
    for k, (name, img) in enumerate(tiles):
        x, y = (k % cols) * w, (k // cols) * (h + label)
        draw.text((x + 10, y + 6), name, fill="black")
        sheet.paste(img.resize((w, h)), (x, y + label))
    sheet.save(out)
    print(f"wrote {out} ({len(tiles)} heatmaps)")


if __name__ == "__main__":
    main()
