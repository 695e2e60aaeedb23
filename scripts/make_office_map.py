"""Write worlds/maps/office.pgm and office.yaml: a small office as ROS map_saver writes a map
(PGM P5; 254 free, 0 occupied, 205 unknown; the map_server YAML beside it).

    python scripts/make_office_map.py            # rewrites worlds/maps/office.{pgm,yaml}

12 m x 8 m at 0.05 m a pixel: outer walls, three rooms off a corridor, 0.8 m doorways,
a few desks, and unknown space (205) outside the building, as a SLAM map has.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

RES = 0.05
W, H = 12.0, 8.0
FREE, OCC, UNKNOWN = 254, 0, 205


def px(m: float) -> int:
    return round(m / RES)


FOLDER = Path(__file__).resolve().parent.parent / "worlds" / "maps"


def main(folder: Path = FOLDER) -> None:
    a = np.full((px(H) + 20, px(W) + 20), UNKNOWN, np.uint8)  # 0.5 m of unknown around
    top, left = 10, 10

    def box(x0, y0, x1, y1, value):  # metres in the map frame (y up) inside the building
        r0, r1 = top + px(H - y1), top + px(H - y0)
        c0, c1 = left + px(x0), left + px(x1)
        a[r0:r1, c0:c1] = value

    box(0, 0, W, H, OCC)
    box(0.1, 0.1, W - 0.1, H - 0.1, FREE)
    box(0, 5.0, W, 5.1, OCC)  # the corridor's north wall, rooms above
    box(4.0, 5.0, 4.1, H, OCC)
    box(8.0, 5.0, 8.1, H, OCC)
    for x in (1.6, 5.6, 9.6):  # doorways 0.8 m wide
        box(x, 5.0, x + 0.8, 5.1, FREE)
    box(0, 2.4, 7.0, 2.5, OCC)  # the open-plan area's wall, with one gap at its end
    box(2.0, 0.8, 3.2, 1.4, OCC)  # desks
    box(4.5, 0.8, 5.7, 1.4, OCC)
    box(9.0, 1.0, 10.5, 1.8, OCC)
    folder.mkdir(parents=True, exist_ok=True)
    h, w = a.shape
    (folder / "office.pgm").write_bytes(f"P5\n{w} {h}\n255\n".encode() + a.tobytes())
    (folder / "office.yaml").write_text(
        "image: office.pgm\n"
        f"resolution: {RES}\n"
        "origin: [-0.5, -0.5, 0.0]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.196\n"
        "mode: trinary\n"
    )


if __name__ == "__main__":
    main()
